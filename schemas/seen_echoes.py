"""What a driver sees round the robot: the echoes of the latest scan (robot frame) and the
ones remembered after they left the laser's view (:mod:`navigation.echo_memory`: the sides
and the back, which a turning body sweeps), computed once per scan. VFF's rectangle,
repulsion and guards and Recovery's turn guard read the same."""

from __future__ import annotations

import numpy as np

from navigation.echo_memory import EchoMemory
from navigation.echo_memory import warm_up as warm_echo_memory
from navigation.virtual_force_field import laser_points
from robot_interface.messages import LaserScan


class SeenEchoes:
    """Echoes closer than ``window`` m are remembered for ``memory_s`` s on a grid of
    ``memory_cell`` m."""

    def __init__(self, memory_s: float, memory_cell: float, window: float) -> None:
        warm_echo_memory()  # the first scan must not wait for numba
        self._memory = EchoMemory(memory_s, memory_cell)
        self._window = window
        self._seq = -1  # seq of the scan whose echoes _seen holds
        self._seen: tuple[np.ndarray, tuple[np.ndarray, np.ndarray]] | None = None
        self._around: np.ndarray | None = None  # both stacked, once per scan (see around)

    def clear(self) -> None:
        self._memory.clear()
        self._seq = -1

    def of(self, scan: LaserScan) -> tuple[np.ndarray, tuple[np.ndarray, np.ndarray]]:
        """(the scan's robot-frame echoes (N, 2) m, (the remembered ones out of its view,
        their weights)), after remembering the scan's own."""
        if scan.seq != self._seq or self._seen is None:
            self._seq, self._around = scan.seq, None
            pose = (scan.x, scan.y, scan.theta)
            points = laser_points(scan.ranges_array(), scan.angle_min, scan.angle_increment,
                                  scan.range_max)
            self._memory.add(scan.stamp, pose, points, within=self._window)
            angle_max = scan.angle_min + scan.angle_increment * (scan.count - 1)
            self._seen = (points, self._memory.out_of_view(
                pose, scan.angle_min, angle_max, scan.angle_increment))
        return self._seen

    def around(self, scan: LaserScan) -> np.ndarray:
        """Every echo round the robot, seen or remembered, robot frame (N, 2) m: stacked once
        per scan, for a driver's guards ask it several times in one iteration."""
        points, (hidden, _) = self.of(scan)
        if self._around is None:
            self._around = np.vstack((points, hidden)) if len(hidden) else points
        return self._around
