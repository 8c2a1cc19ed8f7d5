"""ROS 2 for jde-nav: a ROS 2 robot as the stack's robot (``jde ros2 robot``) and the stack
seen from ROS 2 tools (``jde ros2 expose``). rclpy is imported lazily (:mod:`ros2_bridge.ros`):
without the ``ros2`` extra every command says in one line what to install."""
