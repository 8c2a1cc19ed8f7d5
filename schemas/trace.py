"""Run traces: pose samples tagged with the schema in control, the reference route and the
field, kept as a :class:`RunTrace` message and written as ``<stem>.npz`` plus the paper's
Fig. 5 as ``<stem>.png`` (:mod:`navigation.figure`).

npz arrays: ``goal_id``, ``phase``, ``reason``, ``controllers`` (index → schema name),
``samples`` (N×5 float32: stamp s, x m, y m, speed m/s, controller index, -1 = none),
``breaks`` (sample indices where a new simulation began: the simulator restarted) and,
when a field was built, ``status``, ``message``, ``goal`` (2, m), ``start`` (2, m),
``resolution`` (m), ``origin`` (2, m), ``map_version``, ``field`` and ``target`` (H×W
float32, m, inf = impassable / unreached), ``route`` (N×2 float32, world m), ``build_time_s``.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from jde_runtime.plumbing.files import atomic_path
from jde_runtime.wire.codec import pack_array
from navigation.figure import render_run_png
from robot_interface.messages import Pose
from schemas.navigation_messages import GradientField, RunTrace


class TraceRecorder:
    """Collects the pose samples of one run (one per distinct Pose stamp)."""

    def __init__(self) -> None:
        self._rows: list[tuple[float, float, float, float, float]] = []
        self._controllers: list[str] = []
        self._breaks: list[int] = []
        self._last_stamp = -math.inf

    def mark_break(self) -> None:
        """A new simulation begins: the next sample starts a new piece of the run."""
        if self._rows and (not self._breaks or self._breaks[-1] != len(self._rows)):
            self._breaks.append(len(self._rows))
        self._last_stamp = -math.inf

    def add(self, pose: Pose) -> None:
        if pose.stamp == self._last_stamp:
            return
        self._last_stamp = pose.stamp
        index = -1
        if pose.controller:
            if pose.controller not in self._controllers:
                self._controllers.append(pose.controller)
            index = self._controllers.index(pose.controller)
        self._rows.append((pose.stamp, pose.x, pose.y, pose.v, float(index)))

    def __len__(self) -> int:
        return len(self._rows)

    def message(self, goal_id: int, phase: str, reason: str,
                gradient: GradientField | None) -> RunTrace:
        samples = np.array(self._rows, np.float32).reshape(-1, 5)
        return RunTrace(goal_id=goal_id, phase=phase, reason=reason,
                        controllers=list(self._controllers), samples=pack_array(samples),
                        gradient=gradient, breaks=list(self._breaks))


def owners(trace: RunTrace) -> list[str]:
    """The schema in control at each sample ("" = none)."""
    names = trace.controllers
    return [names[int(i)] if 0 <= int(i) < len(names) else ""
            for i in trace.samples_array()[:, 4]]


def write_trace(trace: RunTrace, directory: str | Path, stem: str) -> Path:
    """Write ``<directory>/<stem>.npz`` and, when the trace holds a field, the figure
    ``<stem>.png``, each atomically (a reader never finds half a file); return the npz
    path."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / f"{stem}.npz"
    samples = trace.samples_array()
    arrays: dict[str, np.ndarray] = dict(
        goal_id=np.array(trace.goal_id), phase=np.array(trace.phase),
        reason=np.array(trace.reason), controllers=np.array(trace.controllers, dtype=str),
        samples=samples, breaks=np.array(trace.breaks, dtype=np.int64))
    gradient = trace.gradient
    if gradient is not None:
        arrays.update(
            status=np.array(gradient.status), message=np.array(gradient.message),
            goal=np.array([gradient.goal_x, gradient.goal_y]),
            start=np.array([gradient.start_x, gradient.start_y]),
            resolution=np.array(gradient.resolution),
            origin=np.array([gradient.origin_x, gradient.origin_y]),
            map_version=np.array(gradient.map_version),
            build_time_s=np.array(gradient.build_time_s))
        if gradient.status == "ok":
            arrays.update(field=gradient.field_array(), target=gradient.target_array(),
                          route=gradient.route_array())
    with atomic_path(path) as temporary:
        np.savez_compressed(temporary, **arrays)
    if gradient is not None and gradient.status == "ok":
        with atomic_path(path.with_suffix(".png")) as temporary:
            render_run_png(temporary, gradient.field_array(), gradient.resolution,
                           (gradient.origin_x, gradient.origin_y), gradient.route_array(),
                           samples[:, 1:3], owners(trace), (gradient.goal_x, gradient.goal_y))
    return path


def read_trace(path: str | Path) -> RunTrace:
    """Inverse of :func:`write_trace` (raises OSError / KeyError / ValueError when the file
    is not a trace)."""
    with np.load(path, allow_pickle=False) as data:
        gradient = None
        if "status" in data:
            goal, start, origin = data["goal"], data["start"], data["origin"]
            extra = {}
            if "field" in data:
                field = data["field"]
                extra = dict(width=int(field.shape[1]), height=int(field.shape[0]),
                             field=pack_array(field), target=pack_array(data["target"]),
                             route=pack_array(data["route"]))
            gradient = GradientField(
                goal_id=int(data["goal_id"]), status=str(data["status"]),
                message=str(data["message"]), goal_x=float(goal[0]), goal_y=float(goal[1]),
                start_x=float(start[0]), start_y=float(start[1]),
                map_version=int(data["map_version"]), resolution=float(data["resolution"]),
                origin_x=float(origin[0]), origin_y=float(origin[1]),
                build_time_s=float(data["build_time_s"]), **extra)
        return RunTrace(goal_id=int(data["goal_id"]), phase=str(data["phase"]),
                        reason=str(data["reason"]),
                        controllers=[str(c) for c in data["controllers"]],
                        samples=pack_array(data["samples"]), gradient=gradient,
                        breaks=[int(b) for b in data["breaks"]] if "breaks" in data else [])
