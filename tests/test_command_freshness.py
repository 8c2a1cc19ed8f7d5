"""simulator.freshness on a fake clock: which motor commands are still fresh when they
arrive (a healed partition's burst must not drive)."""

from __future__ import annotations

from jde_runtime.wire.runtime_messages import MotorCommand
from simulator.freshness import HISTORY, CommandFreshness

MAX_AGE_S = 0.5


def stepped(rate: float, steps: int, dt: float = 0.01) -> CommandFreshness:
    """A simulation at ``rate`` × wall time for ``steps`` steps of ``dt`` sim seconds,
    starting at wall 100 s."""
    freshness = CommandFreshness(MAX_AGE_S)
    for i in range(steps):
        freshness.at(i * dt, 100.0 + i * dt / rate)
    return freshness


def drive(stamp: float) -> MotorCommand:
    return MotorCommand(v=0.5, w=0.1, stamp=stamp)


def test_age_is_wall_time_whatever_the_rate():
    for rate in (0.5, 1.0, 10.0):
        freshness = stepped(rate, 1000)  # sim 0..9.99 s
        wall_at_5 = 100.0 + 5.0 / rate
        assert freshness.fresh(drive(5.0), wall_at_5 + MAX_AGE_S - 1e-3), rate
        assert not freshness.fresh(drive(5.0), wall_at_5 + MAX_AGE_S + 1e-3), rate


def test_a_stop_and_an_unstamped_command_always_pass():
    freshness = stepped(1.0, 100)
    late = 1000.0  # long after anything
    assert freshness.fresh(MotorCommand(v=0.0, w=0.0, stamp=0.5), late)
    assert freshness.fresh(MotorCommand(v=0.3, w=0.0, stamp=0.0), late)
    assert not freshness.fresh(drive(0.5), late)  # the control: stamped, moving, old


def test_a_stamp_from_another_time_line_or_before_the_history_is_refused():
    freshness = stepped(1.0, 100)  # sim 0..0.99 s
    now = 100.99
    assert freshness.fresh(drive(0.99), now)
    assert not freshness.fresh(drive(5.0), now)  # the future: a previous simulator's
    assert not CommandFreshness(MAX_AGE_S).fresh(drive(0.1), now)  # no history at all
    long_run = stepped(1.0, HISTORY + 500)
    newest = (HISTORY + 499) * 0.01
    assert long_run.fresh(drive(newest), 100.0 + newest)
    assert not long_run.fresh(drive(0.01), 100.0 + newest)  # older than the history


def test_a_new_run_starts_the_history_again():
    freshness = stepped(1.0, 500)  # sim 0..4.99 s
    freshness.at(0.0, 200.0)  # reset: time starts again
    freshness.at(0.01, 200.01)
    assert freshness.fresh(drive(0.01), 200.05)
    assert not freshness.fresh(drive(3.0), 200.05)  # the old run's stamp is the future now
