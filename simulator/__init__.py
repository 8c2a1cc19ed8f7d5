"""jde-sim: a pymunk world with a differential-drive robot, a laser, movers and a sim clock."""
