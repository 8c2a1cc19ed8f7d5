"""Seeing the robot: the live web view (``jde view``), the Foxglove bridge, recordings of
runs as MCAP (``jde record``) and their replay over Zenoh (``jde replay``)."""
