"""The one declaration of the simulator's parameters (:mod:`jde_runtime.config.settings`):
type, range with unit and meaning. Their values, beside longer comments, are in
``simulator/params.yaml``, which the loader checks against this class."""

from __future__ import annotations

from dataclasses import dataclass

from jde_runtime.config.runtime_settings import LockstepParty
from jde_runtime.config.settings import Settings, param


@dataclass(frozen=True)
class SimulatorSettings(LockstepParty):
    """The ``simulator:`` section."""

    dt: float = param(0.0001, 0.05, "s", doc="physics step, sim time")
    clock_hz: float = param(0.1, 10000, "Hz", doc="Clock publication rate, sim time")
    pose_hz: float = param(0.1, 10000, "Hz",
                           doc="Pose publication rate (robot and intruder), sim time")
    laser_hz: float = param(0.1, 10000, "Hz", doc="LaserScan publication rate, sim time")
    laser_beams: int = param(1, 100000, "beams", doc="beams per scan")
    laser_fov_deg: float = param(1, 360, "deg", doc="laser field of view, centred ahead")
    laser_range: float = param(0.1, 1000, "m", doc="laser maximum range (= no echo)")
    laser_noise: float = param(0, 10, "m", doc="std of the Gaussian range noise (0 = none)")
    watchdog_s: float = param(0.001, 3600, "s",
                              doc="sim time without a valid motor command before braking to a stop")
    max_command_age_s: float = param(
        0.01, 3600, "s", doc="wall time since a command's stamp after which it never drives")
    intruder_radius: float = param(0.01, 10, "m", doc="radius of the teleoperated second robot")
    mass: float = param(0.01, 1000000, "kg", doc="the robot's mass (inertia: a uniform disc)")
    friction: float = param(0.001, 10, doc="tyre friction coefficient: lateral grip ≤ friction × g")
    seed: int | None = param(0, 4294967295, doc="laser noise seed (None = random)")
    stats_period_s: float = param(0.01, 3600, "s", doc="wall time between SimStats")
    latency_window: int = param(1, 1000000, "samples",
                                doc="samples in the command latency percentiles")
    realtime_priority: int = param(
        doc="SCHED_FIFO priority of every thread, at --rate 1 or slower (0 = normal policy)")


PARAMETERS: dict[str, type[Settings]] = {"simulator": SimulatorSettings}
