"""Obstacles: a perceptive schema for what the laser sees that the map does not hold.

Every new scan, the echoes the distance field does not explain (echoes on its finite cells,
not the map's obstacles) update an evidence grid of the field's shape (when each cell was
last seen free, since when it has been hit: :mod:`navigation.evidence`), and are clustered and
tracked (:mod:`navigation.tracking`): a track that travels, into cells seen free just before,
is a mover. The tracks, with their velocities, are the ``movers`` stimulus (TrackedObstacles)
that Give-Way predicts from; the cells hit again and again (``persist_hits`` scans over
``persist_s``) and not crossed by a beam since, away from every mover, are the ``sensed``
stimulus (SensedObstacles): what stays in the way, for Build-Gradient to put in the field.
A cell a beam crosses again leaves it (unblocked). Navigation wakes it with the drivers,
for the goal being driven to (``goal_id``: the field that tells the map's echoes apart)."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from jde_runtime.config.settings import SettingsOf
from jde_runtime.core.schema import Schema
from jde_runtime.core.states import SchemaKind
from navigation._params import from_mapping
from navigation.echo_filter import to_world, unexplained
from navigation.echo_filter import warm_up as warm_echo_filter
from navigation.evidence import EvidenceGrid
from navigation.evidence import warm_up as warm_evidence
from navigation.tracking import Tracker, TrackerParams, clusters
from robot_interface.messages import LaserScan
from schemas.field_input import Field, FieldInput
from schemas.navigation_messages import (
    SENSED_STIMULUS,
    TRACKS_STIMULUS,
    SensedObstacles,
    TrackedObstacle,
    TrackedObstacles,
)
from schemas.navigation_parameters import ObstaclesSettings


def scan_echoes(scan: LaserScan) -> tuple[np.ndarray, np.ndarray]:
    """(ranges (N,), robot-frame points (N, 2), one per beam; beams without echo at their
    range, which callers mask out)."""
    ranges = scan.ranges_array().astype(np.float64)
    angles = scan.angle_min + scan.angle_increment * np.arange(len(ranges))
    return ranges, np.column_stack((ranges * np.cos(angles), ranges * np.sin(angles)))


class Obstacles(Schema):
    kind = SchemaKind.PERCEPTIVE
    node = "obstacles"

    settings = SettingsOf(ObstaclesSettings)

    def setup(self) -> None:
        warm_evidence()  # the first iterations must not wait for numba
        warm_echo_filter()
        self._algorithm = from_mapping(TrackerParams, dataclasses.asdict(self.settings))
        self._tracker = Tracker(self._algorithm)
        self._evidence: EvidenceGrid | None = None
        self._scan = self.ctx.subscribe(self.ctx.keys.laser, LaserScan)
        self._field = FieldInput(self.ctx)
        self._key = self.ctx.keys.stimulus(TRACKS_STIMULUS)
        self._sensed_key = self.ctx.keys.stimulus(SENSED_STIMULUS)
        self._seq = -1
        self._latest: TrackedObstacles | None = None
        self._sensed: SensedObstacles | None = None
        self._sensed_at = -math.inf
        self.ctx.serve(self._key, lambda: self._latest)
        self.ctx.serve(self._sensed_key, lambda: self._sensed)

    def on_modulate(self, changed: dict[str, Any]) -> None:
        settings = from_mapping(TrackerParams, dataclasses.asdict(self.settings))
        if settings != self._algorithm:
            self._algorithm = settings
            self._tracker = Tracker(settings)

    def on_wake(self) -> None:
        self._forget()

    def on_clock_reset(self) -> None:
        self._forget()  # a new simulation: what was seen belongs to another world

    def _forget(self) -> None:
        self._tracker.clear()
        if self._evidence is not None:
            self._evidence.clear()
        self._seq = -1
        self._sensed = None
        self._sensed_at = -math.inf

    def _grid(self, field: Field) -> EvidenceGrid:
        grid = self._evidence
        if grid is None or not grid.matches(field.field.shape, field.resolution, field.origin):
            grid = self._evidence = EvidenceGrid(field.field.shape, field.resolution,
                                                 field.origin)
        return grid

    def iterate(self) -> None:
        scan = self._scan.value
        if scan is None or scan.seq == self._seq:
            return
        field = self._field.get(self.settings.goal_id)
        if field is None:
            return
        self._seq = scan.seq
        pose = (scan.x, scan.y, scan.theta)
        ranges, points = scan_echoes(scan)
        echo = np.isfinite(ranges) & (ranges > 0.0) & (ranges < scan.range_max)
        unexpected = echo & unexplained(points, pose, field.field, field.resolution,
                                        field.origin)
        world = to_world(points[unexpected], pose)
        grid = self._grid(field)
        # Asked before this scan marks its own beams: was the space a little behind the
        # echo (inside what reflected it, past its surface cell, which beams grazing it may
        # have crossed) free a moment ago? Then what is there walked in.
        ray = world - (scan.x, scan.y)
        ray /= np.maximum(np.hypot(ray[:, 0], ray[:, 1]), 1e-9)[:, None]
        fresh = grid.seen_free(world + self.settings.fresh_depth * ray,
                               scan.stamp - self.settings.fresh_s)
        grid.update(scan.stamp, pose, ranges, scan.angle_min, scan.angle_increment,
                    scan.range_max, unexpected)
        found = clusters(world, (scan.x, scan.y), self._algorithm, fresh)
        tracks = self._tracker.update(scan.stamp, found)
        obstacles = []
        for track in tracks:
            x, y = track.position(scan.stamp)
            obstacles.append(TrackedObstacle(id=track.id, x=x, y=y, vx=track.vx, vy=track.vy,
                                             radius=track.radius,
                                             moving=track.moving(self._algorithm)))
        message = TrackedObstacles(stamp=scan.stamp, seq=scan.seq, obstacles=obstacles)
        self._latest = message
        self.ctx.publish(self._key, message)
        if scan.stamp - self._sensed_at >= self.settings.sensed_period_s \
                or scan.stamp < self._sensed_at:
            self._sensed_at = scan.stamp
            self._publish_sensed(scan.stamp, grid, [o for o in obstacles if o.moving])

    def _publish_sensed(self, stamp: float, grid: EvidenceGrid,
                        movers: list[TrackedObstacle]) -> None:
        """The persistent cells away from the movers, when they changed."""
        cells = grid.persistent(stamp, self.settings.persist_s,
                                self.settings.persist_hits)
        rows, cols = np.nonzero(cells)
        if len(rows) and movers:
            xs = grid.origin[0] + (cols + 0.5) * grid.resolution
            ys = grid.origin[1] + (rows + 0.5) * grid.resolution
            keep = np.ones(len(rows), bool)
            for mover in movers:
                keep &= np.hypot(xs - mover.x, ys - mover.y) > mover.radius + float(
                    self.settings.mover_clearance)
            rows, cols = rows[keep], cols[keep]
        flat = (rows * grid.shape[1] + cols).astype("<i4")
        previous = self._sensed
        if previous is not None and previous.cells == flat.tobytes():
            return
        self._sensed = SensedObstacles(stamp=stamp, width=grid.shape[1], height=grid.shape[0],
                                       resolution=grid.resolution, origin_x=grid.origin[0],
                                       origin_y=grid.origin[1], cells=flat.tobytes())
        self.ctx.publish(self._sensed_key, self._sensed)
