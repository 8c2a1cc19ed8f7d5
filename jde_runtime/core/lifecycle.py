"""The life of one hosted schema, without any transport: its state, the transitions and the
order of the user's hooks, the period grid of its iterations, the guarded hook calls, the
parameter merge and the schema-side gate. Written once, used by every host.

:class:`HostedSchema` is the schema's :class:`~jde_runtime.core.schema.SchemaContext` and owns its
lifecycle, the way py_trees' ``Behaviour.tick()`` owns the order of a behaviour's hooks. A host
(:class:`jde_runtime.transport.host.SchemaHost` over Zenoh, :class:`harness.local.LocalContext` in
one
process, ``tests.schema_fakes.FakeContext`` in unit tests) subclasses it and provides only the
transport: how motor commands, activation requests and iteration reports leave, and the
``now`` / ``subscribe`` / ``query`` / ``publish`` / ``serve`` / ``child_state`` side.

The order of the hooks, for every host:

* ``setup()`` once, before the process announces itself;
* a command from the runtime (:meth:`HostedSchema.command`): merge the modulation parameters,
  ``on_modulate(changed)`` (a ValueError there refuses the modulation: it is undone), then
  the state transition — on waking ``on_wake()`` then
  ``on_state(old, new)``; on sleeping ``on_state(old, new)`` then ``on_sleep()``;
* every ``period`` seconds of schema time while awake (:meth:`HostedSchema.tick`):
  ``preconditions()`` (actuation schemas), the iteration report, ``iterate()`` — except that
  an ACTIVE schema whose preconditions hold runs ``iterate()`` before its report (its motor
  command is what the robot waits for, and that report changes nothing the runtime decides);
* also, outside lockstep, when an input subscribed with ``iterate_on_arrival`` arrives
  (:meth:`HostedSchema.arrived`): the same iteration at once, and the next periodic one
  postponed (see there);
* when the schema clock goes back or a new simulation begins: ``on_clock_reset()``.

When the runtime is lost, an awake schema is *suspended* (:meth:`HostedSchema.suspend`): no
hook runs, nothing passes the gate, its state and parameters are kept, so a new runtime can
resume it where it was (the goal survives a runtime restart).
"""

from __future__ import annotations

import functools
import logging
import math
import time
from collections.abc import Callable
from typing import Any

from jde_runtime.core.period_grid import DEFAULT_PERIOD, GRID_TOLERANCE, next_instant, usable_period
from jde_runtime.core.schema import Schema
from jde_runtime.core.states import SchemaKind, SchemaState
from jde_runtime.wire.runtime_messages import IterationReport, MotorCommand

ParamsMerger = Callable[[dict[str, Any], dict[str, Any], logging.Logger,
                         set[tuple[str, str]]], dict[str, Any]]
"""``merge(params, updates, log, reported)``: apply a command's modulation to the schema's
parameters in place, each value checked against its range, and return what changed (each
refusal logged once per ``reported`` mark). The configuration provides it
(:func:`jde_runtime.config.params.modulation_merger`): the lifecycle reads no parameter file."""

ARRIVAL_GRACE = 1.5  # periods from an iteration on arrival to the next periodic one


class HostedSchema:
    """One schema instance with its lifecycle; subclasses add the transport."""

    def __init__(self, schema_type: type[Schema], name: str, params: dict[str, Any],
                 merge: ParamsMerger, log: logging.Logger | None = None) -> None:
        self.name = name
        self.kind = schema_type.kind
        self.log = log or logging.getLogger(f"jde.{name}")
        self.iterations = 0
        self.last_duration = 0.0  # s wall, of the latest iteration
        self.command_seq = 0  # seq of the latest command applied
        self.parent = ""  # who woke it, from the runtime's commands ("" = operator / none)
        self.suspended = False
        self._state = SchemaState.SLEPT
        self._next_due: float | None = None
        self._merge = merge
        self._grid_period = DEFAULT_PERIOD  # s: the period of the latest grid computation
        self._refused: set[tuple[str, str]] = set()  # modulations already logged as refused
        self._bad_clock = False  # a non-finite clock was already logged
        self.schema = schema_type(self, params)

    # --- the transport, provided by each host ------------------------------------------------
    def send_motors(self, command: MotorCommand) -> None:
        """Hand a gated motor command to the runtime's motor gate."""
        raise NotImplementedError

    def send_request(self, child: str, action: str, params: dict[str, Any]) -> None:
        """Hand a gated activation request (wake / sleep / modulate) to the runtime."""
        raise NotImplementedError

    def send_report(self, report: IterationReport) -> None:
        """Hand an iteration report to the runtime."""
        raise NotImplementedError

    def changed(self) -> None:
        """The state or the parameters changed (a host may refresh what it serves)."""

    def drive_changed(self) -> None:
        """A command, a suspension or the stop was applied: whether the schema may drive, or
        its parameters, may have changed (a host follows it with the process's real-time
        priority, :mod:`jde_runtime.plumbing.driving_priority`)."""

    # --- the schema-side gate (SchemaContext) -----------------------------------------------
    @property
    def state(self) -> SchemaState:
        return self._state

    @property
    def active(self) -> bool:
        return self._state is SchemaState.ACTIVE and not self.suspended

    def command_motors(self, v: float, w: float, stamp: float = 0.0, seq: int = 0) -> bool:
        if not self.active or self.kind is not SchemaKind.ACTUATION:
            self.log.debug("motor command dropped: %s is %s", self.name, self._state.value)
            return False
        self.send_motors(MotorCommand(v=float(v), w=float(w), source=self.name,
                                      stamp=max(0.0, float(stamp)), seq=int(seq)))
        return True

    def wake(self, child: str, **params: Any) -> bool:
        return self._request(child, "wake", params)

    def sleep(self, child: str) -> bool:
        return self._request(child, "sleep", {})

    def modulate(self, child: str, **params: Any) -> bool:
        return self._request(child, "modulate", params)

    def _request(self, child: str, action: str, params: dict[str, Any]) -> bool:
        if not self.active:
            self.log.debug("%s of %s dropped: %s is %s", action, child, self.name,
                           self._state.value)
            return False
        self.send_request(child, action, dict(params))
        return True

    # --- the lifecycle ------------------------------------------------------------------------
    def setup(self) -> None:
        self.call("setup", self.schema.setup)

    def command(self, state: SchemaState, params: dict[str, Any], seq: int = 0,
                parent: str = "") -> None:
        """Apply a command of the runtime: modulation parameters first, then the state."""
        self.command_seq = seq
        self.parent = parent
        if self.suspended:
            self.suspended = False
            self.log.warning("resumed by the runtime as %s", state.value)
        previous = dict(self.schema.params)
        changed = self._merge(self.schema.params, params, self.log, self._refused)
        if changed:
            self._modulate(changed, previous)
        self.transition(state)
        self.drive_changed()

    def _modulate(self, changed: dict[str, Any], previous: dict[str, Any]) -> None:
        """Run ``on_modulate``. Values each in range may still disagree together (a lower
        bound above its upper one): a schema refuses them by raising ValueError, and the
        modulation is undone, its derived settings rebuilt from the previous values."""
        refusals: list[ValueError] = []

        def modulate() -> None:
            try:
                self.schema.on_modulate(changed)
            except ValueError as error:
                refusals.append(error)

        self.call("on_modulate", modulate)  # any other failure is logged there, as for any hook
        if refusals:
            self.log.warning("modulation %s refused: %s; parameters kept", changed,
                             refusals[0])
            self.schema.params.clear()
            self.schema.params.update(previous)
            self.call("on_modulate", self.schema.on_modulate,
                      {key: previous[key] for key in changed})
            return
        self.changed()

    def transition(self, new: SchemaState) -> None:
        """Move to ``new``, calling the hooks in their order (see the module docstring)."""
        old = self._state
        if self.kind is SchemaKind.PERCEPTIVE and new in (SchemaState.CHECKING,
                                                          SchemaState.READY):
            self.log.warning("perceptive schema told to be %s: treated as ACTIVE", new.value)
            new = SchemaState.ACTIVE
        if new is old:
            return
        if not new.awake:
            self.call("on_state", self.schema.on_state, old, new)
            self.call("on_sleep", self.schema.on_sleep)
            self._state = new
        else:
            self._state = new
            if not old.awake:
                self._next_due = None  # iterate at once: the runtime waits for preconditions
                self.call("on_wake", self.schema.on_wake)
            self.call("on_state", self.schema.on_state, old, new)
        self.log.info("%s → %s", old.value, new.value)
        self.changed()

    def suspend(self) -> None:
        """The runtime is lost: keep state and parameters, run nothing until commanded."""
        if self._state.awake and not self.suspended:
            self.suspended = True
            self.log.warning("runtime lost: suspended as %s until a runtime commands it",
                             self._state.value)
            self.changed()
            self.drive_changed()

    def clock_reset(self) -> None:
        """The schema clock went back or a new simulation began."""
        self._next_due = None
        self.call("on_clock_reset", self.schema.on_clock_reset)

    def stop(self) -> None:
        """The host is shutting down: an awake schema goes to sleep (its on_sleep runs)."""
        self.suspended = False
        if self._state.awake:
            self.transition(SchemaState.SLEPT)
            self.drive_changed()

    def restart_period_grid(self) -> None:
        """Time jumped (a new simulation, the first sim clock): iterate at the next tick."""
        self._next_due = None

    def seconds_to_due(self, now: float) -> float | None:
        """Schema seconds until the next iteration is due (None while asleep or unknown)."""
        if not self._state.awake or self.suspended or self._next_due is None:
            return None
        return max(0.0, self._next_due - now)

    def tick(self, now: float) -> bool:
        """Iterate if awake and due at ``now`` (schema seconds); True if it iterated."""
        if not self._state.awake or self.suspended:
            return False
        if not math.isfinite(now):  # no clock a host validates gets here; log it once
            if not self._bad_clock:
                self._bad_clock = True
                self.log.error("ignored a non-finite clock value %r", now)
            return False
        period = self._period()
        if self._next_due is None or self._next_due - now > 2.0 * period:
            # The first tick, or the clock went back without the host noticing (a stray
            # clock far ahead was followed by the real one): the grid restarts from now.
            self._next_due = now
        if now + 1e-9 < self._next_due:
            return False
        self.iterate_now(now)
        # Later iterations fall on multiples of the period, so schemas of one period iterate
        # at the same instants, right after the sensor data published at those instants.
        self._next_due = next_instant(now, self._period())
        return True

    def arrived(self, now: float, stamp: float | None = None) -> bool:
        """An input the schema iterates on (subscribed with ``iterate_on_arrival``) arrived,
        stamped ``stamp`` (None: unstamped): iterate at ``now`` if awake; True if it iterated.
        Data that do not fall on the period grid (a ROS 2 laser's scans come at any phase of
        it) are then used as they come instead of waiting up to a period for the next grid
        instant. Data stamped at the next grid instant are that instant's (a simulator's,
        published right before its clock): the periodic iteration takes them as the clock
        of that instant arrives, as before. After an iteration on arrival the next periodic
        one is postponed to ARRIVAL_GRACE periods later, so inputs at the period's rate, a
        little early or late, each make the iteration, and without them the schema goes on
        at its period (back on the grid). Lockstep hosts never call it: there the runtime
        orders every iteration."""
        if not self._state.awake or self.suspended or not math.isfinite(now):
            return False
        period = self._period()
        if self._next_due is None or self.awaits(stamp):  # just woken: the tick, at once
            return False
        if now + 1e-9 >= self._next_due:
            # The periodic iteration is overdue (this thread was late, e.g. descheduled): the
            # tick makes it at once, with these data, and stays on the grid. Made here, it
            # would set the next one 1.5 periods from now, and a simulator's scans (stamped
            # at the next instant, arriving before its clock) would never be awaited again.
            return False
        self.iterate_now(now)
        self._next_due = now + ARRIVAL_GRACE * period
        return True

    def awaits(self, stamp: float | None) -> bool:
        """Are data stamped ``stamp`` the next periodic iteration's (stamped at its grid
        instant)? Then their arrival wakes nobody. Safe from a transport thread: it reads
        two numbers the schema's thread writes."""
        due = self._next_due
        return (due is not None and stamp is not None
                and abs(stamp - due) <= GRID_TOLERANCE * self._grid_period)

    def _period(self) -> float:
        """The schema's period (s), usable by the grid whatever its hook returns."""
        self._grid_period = usable_period(self.call("period", _period, self.schema))
        return self._grid_period

    def iterate_at(self, now: float) -> float | None:
        """Lockstep: iterate at ``now`` because the runtime says so (it knows the grid too),
        if awake; return the next instant on the grid, None when it did not iterate."""
        if not self._state.awake or self.suspended:
            return None
        self.iterate_now(now)
        self._next_due = next_instant(now, self._period())
        return self._next_due

    def iterate_now(self, now: float) -> bool:
        """One iteration: preconditions (actuation schemas), the report, then ``iterate``
        (unless the report put the schema to sleep); an ACTIVE schema whose preconditions
        hold iterates first (see below). Returns the preconditions."""
        started = time.perf_counter()
        wall_time = time.time()
        holds = True
        if self.kind is SchemaKind.ACTUATION:
            holds = bool(self.call("preconditions", self.schema.preconditions))
        self.iterations += 1
        # Said as it stands now, and built only when sent: after the motor command if first.
        report = functools.partial(
            IterationReport, name=self.name, iteration=self.iterations, stamp=max(0.0, now),
            preconditions=holds, state=self._state.value, duration_s=self.last_duration,
            seq=self.command_seq, wall_time=wall_time)
        if holds and self.active:
            # Its report changes nothing the runtime decides (the winner stays the winner),
            # so its motor command leaves first: it is what the robot waits for.
            self.call("iterate", self.schema.iterate)
            self.send_report(report())
        else:
            self.send_report(report())
            if self._state.awake:  # an in-process runtime may have decided at once
                self.call("iterate", self.schema.iterate)
        self.last_duration = time.perf_counter() - started
        return holds

    def arbitrate(self, ready: list[str], awake: list[str]) -> str | None:
        """As a parent: the schema's choice among its awake actuation children (None when
        it chooses nobody or its hook fails). May run on a transport thread."""
        try:
            return self.schema.arbitrate(list(ready), list(awake)) or None
        except Exception:
            self.log.exception("arbitrate hook of %s failed", self.name)
            return None

    def call(self, hook: str, function: Callable[..., Any], *args: Any) -> Any:
        """Run one user hook; an exception is logged and the loop goes on (a failing
        ``preconditions`` counts as not holding)."""
        try:
            return function(*args)
        except Exception:
            self.log.exception("%s hook of %s failed", hook, self.name)
            return False if hook == "preconditions" else None


def _period(schema: Schema) -> float:
    return schema.period
