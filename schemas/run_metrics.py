"""Figures of one navigation run, from its pose samples and reference route (pure numpy).

Used by the integration tests and the behaviour benchmark. Inputs: ``xy`` (N, 2) world m,
``stamps`` (N,) s, ``speeds`` (N,) m/s, ``owners`` (N,) schema in control per sample.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from navigation.grid import path_length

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
