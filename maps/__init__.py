"""Occupancy maps in ROS map_server format, shared by the simulator and the schemas.

``load_map("office")`` loads a map shipped in this directory, ``load_map("some/map.yaml")``
any map_server YAML. See ``maps/README.md`` for the shipped maps and their named places.
"""

from maps.loader import MAPS_DIR, MapError, OccupancyMap, load_map, resolve_map_path, shipped_maps

__all__ = ["MAPS_DIR", "MapError", "OccupancyMap", "load_map", "resolve_map_path",
           "shipped_maps"]
