"""The robot interface: the messages any robot (the simulator, a ROS 2 robot) and the schemas
exchange. The framework (jde_runtime) does not import it."""
