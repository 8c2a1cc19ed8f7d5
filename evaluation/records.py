"""jde-eval's records and their summary: one record per scenario, and per band (the
scenarios' ``band:`` label, "" = all the rest) the success, contacts, near misses, time and
score.

A *near miss* is a run whose ``min_clearance_m`` (the smallest laser range minus the robot
radius) fell below the robot's declared least clearance (``robot.clearance``), contact or
not: the room to spare the planner and the drivers are meant to keep.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any

from navigation.run_metrics import OPTIMAL_SPEED, RunMetrics, barn_score, spl
from simulator.scenario import Scenario


def record(scenario: Scenario, metrics: RunMetrics, reached: bool, reason: str, time_s: float,
           route_m: float) -> dict[str, Any]:
    """One scenario's JSON record (see :mod:`evaluation.evaluate`)."""
    summary = metrics.summary(time_s)
    success = reached and summary["collisions"] == 0
    optimal = scenario.optimal_time_s or route_m / OPTIMAL_SPEED
    return {"name": scenario.name, "band": scenario.band, "reached": reached, "reason": reason,
            **summary, "route_length_m": round(route_m, 3),
            "score": round(barn_score(success, time_s, optimal), 4),
            "spl": round(spl(success, route_m, summary["path_length_m"]), 4)}


def near_miss(item: dict[str, Any], clearance_m: float) -> bool:
    """The run came closer than ``clearance_m`` (m) to a wall or an obstacle."""
    value = item.get("min_clearance_m")
    return value is not None and value < clearance_m


def summarize(records: Iterable[dict[str, Any]], clearance_m: float) -> list[dict[str, Any]]:
    """Per band, in the order the bands first appear: n, reached, success (reached with no
    contact), clean (success and no near miss), runs with contact, contacts, contacts while
    standing, near misses, least clearance (m), mean time of the successes (s) and mean
    score."""
    bands: dict[str, list[dict[str, Any]]] = {}
    for item in records:
        bands.setdefault(item.get("band", ""), []).append(item)
    rows = []
    for band, items in bands.items():
        successes = [r for r in items if r["reached"] and r["collisions"] == 0]
        clearances = [r["min_clearance_m"] for r in items if r.get("min_clearance_m") is not None]
        rows.append({
            "band": band or "all", "n": len(items),
            "reached": sum(bool(r["reached"]) for r in items),
            "success": len(successes),
            "clean": sum(not near_miss(r, clearance_m) for r in successes),
            "runs_with_contact": sum(r["collisions"] > 0 for r in items),
            "contacts": sum(r["collisions"] for r in items),
            "contacts_standing": sum(r.get("collisions_standing", 0) for r in items),
            "near_misses": sum(near_miss(r, clearance_m) for r in items),
            "least_clearance_m": min(clearances) if clearances else math.nan,
            "mean_time_s": (sum(r["time_s"] for r in successes) / len(successes)
                            if successes else math.nan),
            "mean_score": sum(r["score"] for r in items) / len(items)})
    return rows


def format_run(name: str, success: bool, reason: str, time_s: float, score: float,
               clearance_m: float | None, wall_s: float, detail: str = "") -> str:
    """One run as a line of a benchmark's log, as it ends: ``name``, ok or FAIL, the reason,
    the time (sim s), ``detail``, the least clearance (m; nan when none was measured), the
    score and the wall time the run took (s)."""
    clearance = math.nan if clearance_m is None else clearance_m
    return (f"  {name:20} {'ok  ' if success else 'FAIL'} {reason:14} t {time_s:5.1f} s  "
            f"{detail}  clearance {clearance:6.3f} m  score {score:.3f}  ({wall_s:.1f} s wall)")


def format_summary(rows: list[dict[str, Any]], clearance_m: float) -> str:
    """The summary as a table (near miss: clearance below ``clearance_m``)."""
    lines = [f"{'band':10} {'n':>3} {'reached':>7} {'success':>7} {'clean':>5} "
             f"{'contact':>7} {'(stand)':>7} {'near<' + format(clearance_m, 'g'):>8} "
             f"{'least m':>7} {'time s':>6} {'score':>6}"]
    for row in rows:
        lines.append(f"{row['band']:10} {row['n']:3d} {row['reached']:7d} {row['success']:7d} "
                     f"{row['clean']:5d} {row['runs_with_contact']:7d} "
                     f"{row['contacts_standing']:7d} {row['near_misses']:8d} "
                     f"{row['least_clearance_m']:7.3f} {row['mean_time_s']:6.1f} "
                     f"{row['mean_score']:6.3f}")
    return "\n".join(lines)
