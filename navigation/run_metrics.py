"""Figures of navigation runs (pure: numpy and scipy, no transport).

* :class:`RunMetrics` accumulates one run as it happens (poses and scan minima, in sim-time
  order): the figures of a ``jde-eval`` record.
* :func:`run_figures` measures a finished run from its samples and reference route: route
  deviation, shares of each driver, hand-backs (the tests and the behaviour benchmark).
  Inputs: ``xy`` (N, 2) world m, ``stamps`` (N,) s, ``speeds`` (N,) m/s, ``owners`` (N,) the
  schema in control per sample.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from navigation.grid import path_length

IDLE_SOURCES = ("", "runtime")  # Pose.controller values that mean "no schema is driving"
STANDING_SPEED = 0.05  # m/s: below it the robot stands (a contact then is the mover's doing)
STANDING_TURN = 0.1  # rad/s: ... unless it turns faster (a polygon's corners sweep round)


@dataclass
class RunMetrics:
    """Accumulates poses (sim-time ordered) and scan minima of one run.

    Driving time is the sim time during which a schema's command was applied (the pose's
    controller is a schema name); ``vff_fraction`` is VFF's share of it. Clearance is the
    least room between the body's edge and a laser echo (:meth:`navigation.footprint.
    Footprint.scan_clearance`), so it covers the laser's field of view.
    """

    path_length: float = 0.0  # m
    peak_speed: float = 0.0  # m/s, largest |v|
    driving_s: float = 0.0  # s, sim time
    vff_s: float = 0.0  # s, sim time
    min_clearance: float = math.inf  # m, least room from the body to an echo seen
    collisions: int = 0  # total since the reset, from the last pose
    # Contacts that began while the robot stood still (|v| and the previous |v| below
    # STANDING_SPEED, |w| and the previous |w| below STANDING_TURN): hit by a mover it could
    # not get away from. Counted apart, never removed from ``collisions``.
    collisions_standing: int = 0
    poses: int = 0
    _last_speed: float = 0.0  # m/s, |v| of the previous pose
    _last_turn: float = 0.0  # rad/s, |w| of the previous pose
    _last: tuple[float, float, float, str] | None = None  # stamp, x, y, controller

    def add_pose(self, stamp: float, x: float, y: float, v: float, controller: str,
                 collisions: int, w: float = 0.0) -> None:
        """One pose: stamp s (sim), x, y m, forward speed v m/s, the controller whose
        command was applied, collisions since the reset, turn rate w rad/s."""
        if self._last is not None:
            last_stamp, last_x, last_y, last_controller = self._last
            if stamp < last_stamp:  # out of order: keep the newer one
                return
            self.path_length += math.hypot(x - last_x, y - last_y)
            dt = stamp - last_stamp
            if last_controller not in IDLE_SOURCES:
                self.driving_s += dt
                if last_controller == "vff":
                    self.vff_s += dt
        self._last = (stamp, x, y, controller)
        self.peak_speed = max(self.peak_speed, abs(v))
        if (collisions > self.collisions and max(abs(v), self._last_speed) < STANDING_SPEED
                and max(abs(w), self._last_turn) < STANDING_TURN):
            self.collisions_standing += collisions - self.collisions
        self._last_speed, self._last_turn = abs(v), abs(w)
        self.collisions = max(self.collisions, collisions)
        self.poses += 1

    def add_clearance(self, clearance: float) -> None:
        """The least room (m) from the body's edge to an echo of one scan."""
        self.min_clearance = min(self.min_clearance, clearance)

    @property
    def position(self) -> tuple[float, float] | None:
        return None if self._last is None else (self._last[1], self._last[2])

    def summary(self, time_s: float) -> dict[str, float | int | None]:
        """The record's figures for a run of ``time_s`` sim seconds (None = not measured)."""
        clearance = self.min_clearance if math.isfinite(self.min_clearance) else None
        return {
            "time_s": round(time_s, 3),
            "path_length_m": round(self.path_length, 3),
            "collisions": self.collisions,
            "collisions_standing": self.collisions_standing,
            "min_clearance_m": None if clearance is None else round(clearance, 3),
            "mean_speed": round(self.path_length / time_s, 3) if time_s > 0 else 0.0,
            "peak_speed": round(self.peak_speed, 3),
            "vff_fraction": round(self.vff_s / self.driving_s, 3) if self.driving_s > 0 else 0.0,
        }


OPTIMAL_SPEED = 2.0  # m/s: BARN's optimal time is the reference route at this speed


def barn_score(success: bool, time_s: float, optimal_time_s: float) -> float:
    """The BARN challenge's score of one run: success · OT / clip(T, 2·OT, 8·OT) (at most
    0.5: faster than twice the optimal time earns nothing more)."""
    if not success or not optimal_time_s > 0:
        return 0.0
    return optimal_time_s / min(max(time_s, 2.0 * optimal_time_s), 8.0 * optimal_time_s)


def spl(success: bool, route_m: float, path_m: float) -> float:
    """Success weighted by path length: success · route / max(path, route) (1 = the
    reference route exactly)."""
    if not success or not route_m > 0:
        return 0.0
    return route_m / max(path_m, route_m)


RESAMPLE_M = 0.02  # m between the route points the deviation is measured against


def densify(route: np.ndarray, step: float = RESAMPLE_M) -> np.ndarray:
    """(M, 2) points along the polyline ``route`` every ``step`` m or closer."""
    route = np.asarray(route, np.float64).reshape(-1, 2)
    pieces = [route[:1]]
    for a, b in zip(route[:-1], route[1:], strict=True):
        n = max(1, math.ceil(math.hypot(*(b - a)) / step))
        pieces.append(a + (b - a) * (np.arange(1, n + 1) / n)[:, None])
    return np.vstack(pieces)


def route_deviation(xy: np.ndarray, route: np.ndarray) -> np.ndarray:
    """Distance (m) of each sample to the reference route."""
    xy = np.asarray(xy, np.float64).reshape(-1, 2)
    if not len(xy) or len(route) == 0:
        return np.zeros(len(xy))
    distances, _ = cKDTree(densify(route)).query(xy)
    return distances


def overshoot(xy: np.ndarray, goal: tuple[float, float], radius: float) -> float:
    """How far (m) the robot went past the goal after first coming within ``radius`` of it:
    the largest advance beyond the goal along the approach direction (0 when it stopped
    short), measured from that first sample on."""
    xy = np.asarray(xy, np.float64).reshape(-1, 2)
    goal_xy = np.asarray(goal, np.float64)
    near = np.flatnonzero(np.hypot(*(xy - goal_xy).T) <= radius)
    if not len(near):
        return 0.0
    first = near[0]
    before = xy[max(0, first - 5)]
    approach = goal_xy - before
    norm = math.hypot(*approach)
    if norm < 1e-9:
        return 0.0
    beyond = (xy[first:] - goal_xy) @ (approach / norm)
    return float(max(0.0, beyond.max()))


@dataclass(frozen=True)
class RunFigures:
    time_s: float  # s sim time from the first to the last sample while driving
    path_m: float  # m driven
    route_m: float  # m, reference route
    mean_speed: float  # m/s over the driving time
    peak_speed: float  # m/s
    vff_share: float  # fraction of the driving samples under VFF
    follow_share: float  # fraction under Follow-Gradient
    mean_deviation: float  # m from the reference route while driving
    max_deviation: float  # m
    handovers: int  # VFF → Follow-Gradient hand-backs

    @property
    def path_ratio(self) -> float:
        return self.path_m / self.route_m if self.route_m > 0 else math.nan


def run_figures(stamps: np.ndarray, xy: np.ndarray, speeds: np.ndarray,
                owners: Sequence[str], route: np.ndarray,
                drivers: tuple[str, str] = ("follow-gradient", "vff")) -> RunFigures:
    """Figures over the samples driven by one of ``drivers`` (Follow-Gradient, VFF)."""
    owners = np.asarray(list(owners), dtype=object)
    follow, vff = drivers
    driving = np.isin(owners, list(drivers))
    if not driving.any():
        return RunFigures(0.0, 0.0, path_length(route), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0)
    first, last = np.flatnonzero(driving)[[0, -1]]
    span = slice(first, last + 1)
    xy_d = np.asarray(xy, np.float64)[span]
    deviation = route_deviation(xy_d, route)
    time_s = float(stamps[last] - stamps[first])
    path_m = path_length(xy_d)
    sequence = [o for o in owners[span] if o in drivers]
    handovers = sum(1 for a, b in zip(sequence[:-1], sequence[1:], strict=True)
                    if a == vff and b == follow)
    return RunFigures(
        time_s=time_s, path_m=path_m, route_m=path_length(route),
        mean_speed=path_m / time_s if time_s > 0 else 0.0,
        peak_speed=float(np.max(np.abs(speeds[span]))),
        vff_share=float(np.mean(owners[driving] == vff)),
        follow_share=float(np.mean(owners[driving] == follow)),
        mean_deviation=float(deviation.mean()), max_deviation=float(deviation.max()),
        handovers=handovers)
