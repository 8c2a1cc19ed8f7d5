"""Operator tools: the client of a running stack, ``jde-ctl``, teleoperation and ``jde-plan``."""
