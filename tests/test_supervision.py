"""The supervisor's restart policy on a clock of the test's own: the backoff doubles up to its
ceiling, a child that ran a stable period starts again from the first delay, a child that dies
GIVE_UP_DEATHS times within the window is given up, and a refusal (an impostor holds the name)
never counts. The children are real processes that exit at once; only time is the test's."""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from supervisor.supervision import (
    GIVE_UP_DEATHS,
    GIVE_UP_WINDOW_S,
    RESTART_BACKOFF_MAX_S,
    RESTART_BACKOFF_S,
    STABLE_S,
    ProcessSpec,
    Supervisor,
)
from tests.conftest import wait_until

REFUSED = 75  # the exit status the refused child's spec declares as "refused by the runtime"
TICK = 1e-3  # s of the fake clock: "just before" a restart is due


class FakeClock:
    def __init__(self) -> None:
        self.now = 1000.0

    def __call__(self) -> float:
        return self.now


@pytest.fixture
def supervised(tmp_path: Path) -> Iterator[Callable[[int], tuple[Supervisor, FakeClock]]]:
    """Supervisors of one child each ("child", exiting with the status given), each on a clock
    of its own."""
    (tmp_path / "exits.py").write_text("import sys\nsys.exit(int(sys.argv[1]))\n")
    made: list[Supervisor] = []

    def make(status: int) -> tuple[Supervisor, FakeClock]:
        clock = FakeClock()
        supervisor = Supervisor([ProcessSpec("child", "exits", (str(status),),
                                             refused_code=REFUSED)],
                                output=None, cwd=tmp_path, clock=clock,
                                env=dict(os.environ, PYTHONPATH=str(tmp_path), JDE_ZYGOTE="0"))
        made.append(supervisor)
        supervisor.start()
        return supervisor, clock

    try:
        yield make
    finally:
        for supervisor in made:
            supervisor.stop()


def wait_death(supervisor: Supervisor) -> None:
    """Until the supervisor has noticed the death of the child's current process."""
    wait_until(lambda: bool(supervisor.supervise()), 30, interval=0.02, what="the child dead")


def restart_delay(supervisor: Supervisor, clock: FakeClock) -> float:
    """The delay the supervisor waits (on its clock) before restarting the child after the
    death it just noticed: not restarted a tick before, restarted at it."""
    count, died_at = supervisor.restarts["child"], clock.now
    candidates = {RESTART_BACKOFF_S * 2 ** k for k in range(8)} | {RESTART_BACKOFF_MAX_S}
    for delay in sorted(d for d in candidates if d <= RESTART_BACKOFF_MAX_S):
        clock.now = died_at + delay - TICK
        supervisor.supervise()
        assert supervisor.restarts["child"] == count, f"restarted before {delay} s"
        clock.now = died_at + delay
        supervisor.supervise()
        if supervisor.restarts["child"] == count + 1:
            return delay
    raise AssertionError(f"not restarted within {RESTART_BACKOFF_MAX_S} s")


def test_the_backoff_doubles_to_its_ceiling_and_deaths_outside_the_window_never_give_up(
        supervised):
    supervisor, clock = supervised(1)
    lifetime = GIVE_UP_WINDOW_S / (GIVE_UP_DEATHS - 1) + 1.0  # never GIVE_UP_DEATHS in a window
    assert lifetime < STABLE_S  # ... and never a stable run
    delays = []
    for _ in range(8):
        clock.now += lifetime
        wait_death(supervisor)
        delays.append(restart_delay(supervisor, clock))
    expected = [min(RESTART_BACKOFF_MAX_S, RESTART_BACKOFF_S * 2 ** k) for k in range(8)]
    assert delays == expected
    assert expected[-2:] == [RESTART_BACKOFF_MAX_S] * 2  # the ceiling was reached, and held
    assert supervisor.gave_up == []


def test_a_child_that_ran_a_stable_period_starts_again_from_the_first_delay(supervised):
    supervisor, clock = supervised(1)
    for expected in (RESTART_BACKOFF_S, 2 * RESTART_BACKOFF_S, 4 * RESTART_BACKOFF_S):
        wait_death(supervisor)
        assert restart_delay(supervisor, clock) == expected
    clock.now += STABLE_S + 1.0  # this one ran long enough
    wait_death(supervisor)
    assert restart_delay(supervisor, clock) == RESTART_BACKOFF_S


def test_deaths_within_the_window_give_up_but_refusals_never_do(supervised):
    # A child that fails on its own: restarted after each of its first GIVE_UP_DEATHS - 1
    # deaths (the positive control), given up at the next, never started again after.
    broken, clock = supervised(1)
    for _ in range(GIVE_UP_DEATHS - 1):
        wait_death(broken)
        restart_delay(broken, clock)
        assert broken.gave_up == []
    wait_death(broken)
    assert broken.gave_up == ["child"]
    clock.now += GIVE_UP_WINDOW_S * 10
    broken.supervise()
    assert broken.restarts["child"] == GIVE_UP_DEATHS - 1
    # A child refused by the runtime (an impostor holds its name), as fast: twice as many
    # refusals within the window, restarted after every one.
    refused, clock = supervised(REFUSED)
    for count in range(1, 2 * GIVE_UP_DEATHS + 1):
        wait_death(refused)
        restart_delay(refused, clock)
        assert refused.restarts["child"] == count
    assert clock.now - 1000.0 < GIVE_UP_WINDOW_S  # all within one window
    assert refused.gave_up == []
