"""Tracking what moves: clusters of unexpected laser echoes followed from scan to scan, with
their velocity, so the robot can predict where they will be.

Each scan's unexpected echoes (world frame, in beam order; :mod:`navigation.echo_filter`) are
cut into clusters where two neighbouring echoes are more than ``gap`` apart. A cluster is
seen from one side: its centre is fitted as that of a circle of its estimated radius (half
its extent) through the seen arc, starting behind it, which moves far less than the arc's
centroid as the robot walks past a round thing. Clusters are matched to the tracks predicted
to the scan's time (nearest first, within a gate that grows with the track's speed); a
track's velocity is the least-squares slope of its positions over the last ``window_s``,
which is far steadier than differencing two scans of a side that changes as the robot
moves. A track that is not seen coasts on its velocity for ``coast_s`` (a person walking
out of the 180° laser's view beside the robot is still there), then is dropped.

A track is a mover after ``min_hits`` scans when it is faster than ``moving_speed``, has
really gone somewhere (``moving_distance`` over its window: a still thing seen from a moving
robot wobbles, but does not travel) and ``moving_evidence`` of its scans found it where
beams went through just before (:mod:`navigation.evidence`: it walked into free space; a
still thing's new faces were never seen through). It stays a mover for ``still_s`` after it
last was one (a person turning round stands still for a moment).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np

ARC_CENTRE = 0.6  # fraction of the radius the seen arc's centroid lies in front of the centre


@dataclass(frozen=True)
class TrackerParams:
    gap: float = 0.3  # m between neighbouring echoes that splits a cluster
    min_points: int = 2  # echoes of a cluster
    max_extent: float = 1.4  # m: a longer cluster is a wall-like thing, not a mover
    min_radius: float = 0.1  # m, bounds of the estimated radius
    max_radius: float = 0.6
    gate: float = 0.5  # m: a cluster this far (+ speed × dt) from a prediction can match it
    window_s: float = 1.0  # s of positions the velocity is fitted over
    coast_s: float = 1.0  # s a track unseen is still predicted
    moving_speed: float = 0.15  # m/s from which a track moves
    min_hits: int = 4  # scans before a track's velocity counts
    moving_distance: float = 0.25  # m it must have travelled over its window to move
    moving_evidence: int = 2  # scans that found it on cells just seen free
    fresh_fraction: float = 0.5  # of a cluster's echoes on such cells for one of them
    still_s: float = 2.0  # s a mover stays one after it last moved

    def __post_init__(self) -> None:
        if min(self.gap, self.max_extent, self.min_radius, self.gate, self.window_s) <= 0:
            raise ValueError("tracker distances and window_s must be > 0")
        if self.max_radius < self.min_radius or self.coast_s < 0 or self.moving_speed < 0:
            raise ValueError("need max_radius >= min_radius, coast_s >= 0, moving_speed >= 0")
        if self.min_points < 1 or self.min_hits < 1:
            raise ValueError("min_points and min_hits must be >= 1")


@dataclass(frozen=True)
class Cluster:
    x: float  # m, estimated centre (world)
    y: float
    radius: float  # m
    fresh: float = 0.0  # fraction of its echoes on cells seen free just before


@dataclass
class Track:
    id: int
    radius: float  # m
    history: deque[tuple[float, float, float]] = field(default_factory=deque)  # (t, x, y)
    hits: int = 0
    vx: float = 0.0  # m/s
    vy: float = 0.0
    last_seen: float = 0.0  # s
    evidence: int = 0  # scans that saw it on cells seen free just before
    mover_until: float = -math.inf  # s: a mover until then (it last moved still_s before)

    @property
    def speed(self) -> float:
        return math.hypot(self.vx, self.vy)

    def position(self, t: float) -> tuple[float, float]:
        """Where the track is at time ``t`` (its last position moved on by its velocity)."""
        t0, x, y = self.history[-1]
        return x + self.vx * (t - t0), y + self.vy * (t - t0)

    def moving(self, params: TrackerParams) -> bool:
        return self.moves(params) or self.last_seen <= self.mover_until

    def moves(self, params: TrackerParams) -> bool:
        """Moving now (see the module's docstring), without the latch."""
        if (self.hits < params.min_hits or self.speed < params.moving_speed
                or self.evidence < params.moving_evidence):
            return False
        (_, x0, y0), (_, x1, y1) = self.history[0], self.history[-1]
        return math.hypot(x1 - x0, y1 - y0) >= params.moving_distance


def clusters(points: np.ndarray, viewpoint: tuple[float, float], params: TrackerParams,
             fresh: np.ndarray | None = None) -> list[Cluster]:
    """The clusters of world-frame ``points`` (N, 2) in beam order, seen from ``viewpoint``
    (x, y) m; too small or too long ones are left out. ``fresh``: bool (N,), the points on
    cells seen free just before."""
    points = np.asarray(points, np.float64).reshape(-1, 2)
    if not len(points):
        return []
    fresh = np.zeros(len(points), bool) if fresh is None else np.asarray(fresh, bool)
    jumps = np.flatnonzero(np.hypot(*np.diff(points, axis=0).T) > params.gap) + 1
    found = []
    for group, new in zip(np.split(points, jumps), np.split(fresh, jumps), strict=True):
        if len(group) < params.min_points:
            continue
        extent = float(np.hypot(*(group.max(axis=0) - group.min(axis=0))))
        if extent > params.max_extent:
            continue
        radius = min(params.max_radius, max(params.min_radius, 0.5 * extent))
        centre = group.mean(axis=0)
        ray = centre - np.asarray(viewpoint, np.float64)
        norm = math.hypot(*ray)
        if norm > 1e-9:
            centre = centre + ARC_CENTRE * radius * ray / norm
        centre = fit_centre(group, centre, radius)
        found.append(Cluster(float(centre[0]), float(centre[1]), radius, float(new.mean())))
    return found


def fit_centre(points: np.ndarray, guess: np.ndarray, radius: float,
               iterations: int = 8) -> np.ndarray:
    """The centre of a circle of ``radius`` through ``points`` (least squares of the radial
    residuals, fixed-point iteration from ``guess``, which picks the side)."""
    centre = np.asarray(guess, np.float64)
    for _ in range(iterations):
        offset = points - centre
        distance = np.maximum(np.hypot(offset[:, 0], offset[:, 1]), 1e-9)
        centre = (points - radius * offset / distance[:, None]).mean(axis=0)
    return centre


class Tracker:
    """Tracks across scans; :meth:`update` once per scan, in time order."""

    def __init__(self, params: TrackerParams) -> None:
        self.params = params
        self.tracks: list[Track] = []
        self._next_id = 1
        self._time = -math.inf

    def clear(self) -> None:
        self.tracks.clear()
        self._time = -math.inf

    def update(self, stamp: float, found: list[Cluster]) -> list[Track]:
        """Match this scan's clusters to the tracks, update, start and drop tracks; the
        tracks alive now. A stamp earlier than the last one (a reset) starts afresh."""
        if stamp < self._time:
            self.clear()
        self._time = stamp
        params = self.params
        pairs = []
        for i, track in enumerate(self.tracks):
            px, py = track.position(stamp)
            dt = stamp - track.history[-1][0]
            gate = params.gate + track.speed * dt
            for j, cluster in enumerate(found):
                d = math.hypot(cluster.x - px, cluster.y - py)
                if d <= gate:
                    pairs.append((d, i, j))
        used_tracks, used_clusters = set(), set()
        for _, i, j in sorted(pairs):
            if i in used_tracks or j in used_clusters:
                continue
            used_tracks.add(i)
            used_clusters.add(j)
            self._observe(self.tracks[i], stamp, found[j])
        for j, cluster in enumerate(found):
            if j not in used_clusters:
                track = Track(self._next_id, cluster.radius)
                self._next_id += 1
                self._observe(track, stamp, cluster)
                self.tracks.append(track)
        self.tracks = [t for t in self.tracks if stamp - t.last_seen <= params.coast_s]
        return list(self.tracks)

    def _observe(self, track: Track, stamp: float, cluster: Cluster) -> None:
        track.history.append((stamp, cluster.x, cluster.y))
        while track.history and stamp - track.history[0][0] > self.params.window_s:
            track.history.popleft()
        track.hits += 1
        track.last_seen = stamp
        if cluster.fresh >= self.params.fresh_fraction:
            track.evidence += 1
        # Seen partly (at an angle, half hidden) a thing looks smaller, never bigger.
        track.radius = max(0.99 * track.radius, cluster.radius)
        samples = np.array(track.history)
        span = samples[-1, 0] - samples[0, 0]
        if len(samples) >= 3 and span >= 0.3:
            t = samples[:, 0] - samples[:, 0].mean()
            denominator = float(t @ t)
            track.vx = float(t @ (samples[:, 1] - samples[:, 1].mean()) / denominator)
            track.vy = float(t @ (samples[:, 2] - samples[:, 2].mean()) / denominator)
        if track.moves(self.params):
            track.mover_until = stamp + self.params.still_s
