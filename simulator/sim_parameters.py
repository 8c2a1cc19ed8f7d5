"""The one declaration of the simulator's parameters (:mod:`jde_runtime.config.settings`):
type and range with unit. Their values, and what they mean, are in ``simulator/params.yaml``,
which the loader checks against this class."""

from __future__ import annotations

from dataclasses import dataclass

from jde_runtime.config.settings import Settings, param


@dataclass(frozen=True)
class SimulatorSettings(Settings):
    """The ``simulator:`` section."""

    dt: float = param(0.0001, 0.05, "s")
    clock_hz: float = param(0.1, 10000, "Hz")
    pose_hz: float = param(0.1, 10000, "Hz")
    laser_hz: float = param(0.1, 10000, "Hz")
    laser_beams: int = param(1, 100000, "beams")
    laser_fov_deg: float = param(1, 360, "deg")
    laser_range: float = param(0.1, 1000, "m")
    laser_noise: float = param(0, 10, "m")
    watchdog_s: float = param(0.001, 3600, "s")
    max_command_age_s: float = param(0.01, 3600, "s")
    intruder_radius: float = param(0.01, 10, "m")
    mass: float = param(0.01, 1000000, "kg")
    friction: float = param(0.001, 10)
    seed: int | None = param(0, 4294967295)
    stats_period_s: float = param(0.01, 3600, "s")
    latency_window: int = param(1, 1000000, "samples")
    lockstep_wait_s: float = param(0.05, 3600, "s")
    realtime_priority: int = param()


PARAMETERS: dict[str, type[Settings]] = {"simulator": SimulatorSettings}
