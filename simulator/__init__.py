"""jde-sim: a pymunk world with a differential-drive robot, a laser, movers and a sim clock."""

PARAMS = "params.yaml"
"""The simulator's parameters (node ``simulator``, units in the comments)."""

from simulator.sim_parameters import PARAMETERS as PARAMETERS  # noqa: E402
