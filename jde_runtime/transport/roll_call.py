"""Which schema processes are there: their liveliness tokens, their descriptions (asked again
with a backoff while a token stands without one), their hellos, and the first process to
describe itself under a name owning it (:mod:`jde_runtime.security.ownership`). A new owner is
an appearance in the hierarchy, a lost token a death. Runs on the runtime's worker thread."""

from __future__ import annotations

import logging
import queue
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

from jde_runtime.core.arbitration_memory import ArbitrationMemory
from jde_runtime.core.hierarchy import Hierarchy
from jde_runtime.core.states import SchemaKind, SchemaState
from jde_runtime.security.identity import Owner, SchemaHello
from jde_runtime.security.ownership import Ownership
from jde_runtime.transport.runtime_events import Describe, RuntimeEvent
from jde_runtime.wire.keys import OPERATOR

log = logging.getLogger("jde.runtime")

DESCRIBE_ATTEMPTS = 5  # quick attempts (a schema describes itself as soon as it is up)...
DESCRIBE_RETRY_S = 0.2
DESCRIBE_BACKOFF_S = (1.0, 30.0)  # ...then, while its token is held, slower ones, doubling
#   (a schema starting on a loaded machine can answer seconds late; it must not be left out
#   for good, and a token nobody stands behind must not keep the worker busy)


@dataclass
class RollCall:
    """The worker's handlers of the ``alive``, ``hello`` and ``describe`` events."""

    ownership: Ownership
    hierarchy: Hierarchy
    arbitrations: ArbitrationMemory
    events: queue.Queue[RuntimeEvent]
    schema_now: Callable[[], float]
    describe_timeout: float
    tokens: set[str] = field(default_factory=set)  # schema names whose liveliness token is held

    def alive(self, name: str, alive: bool, _attempt: int) -> None:
        if alive:
            self.tokens.add(name)
            self.describe(name, 0)
        else:
            self.tokens.discard(name)
            log.warning("schema %s is gone (liveliness lost)", name)
            self.ownership.schemas.release(name)
            self.gone(name)

    def gone(self, name: str) -> None:
        """``name``'s process is gone: forget its arbitration and take it out of the tree."""
        self.arbitrations.forget(name)
        self.hierarchy.died(name)

    def hello(self, hello: SchemaHello) -> None:
        owner = self.ownership.schemas.get(hello.name)
        if owner is None or owner.instance != hello.instance:
            self.settle(hello.name, self.ownership.describe(hello.name, self.describe_timeout))

    def describe(self, name: str, attempt: int) -> None:
        if attempt and (name not in self.tokens or self.ownership.schemas.get(name) is not None):
            return  # a retry, but gone meanwhile or described (by a hello) meanwhile
        found = self.ownership.describe(name, self.describe_timeout)
        if self.settle(name, found) is not None:
            return
        if attempt + 1 < DESCRIBE_ATTEMPTS:
            delay = DESCRIBE_RETRY_S
        else:
            first, longest = DESCRIBE_BACKOFF_S
            delay = min(first * 2 ** (attempt + 1 - DESCRIBE_ATTEMPTS), longest)
            if attempt + 1 == DESCRIBE_ATTEMPTS:
                log.error("schema %s holds a liveliness token but has not described itself; "
                          "asking again after %g s, then less and less often", name, delay)
        timer = threading.Timer(delay, self.events.put, args=(Describe(name, attempt + 1),))
        timer.daemon = True
        timer.start()

    def settle(self, name: str, candidates: list[Owner]) -> Owner | None:
        """The first process to describe itself under ``name`` owns it; a new owner is a
        (re)appearance in the hierarchy."""
        claim = self.ownership.settle(name, candidates)
        owner = claim.owner
        if claim.replaced is not None:  # a vouched process took the name: a restart
            self.hierarchy.died(name)
        if claim.new:
            self.arbitrations.forget(name)
        if claim.new and owner is not None and owner.description is not None:
            description = owner.description
            log.info("schema %s (%s, period %.3f s, %s) is alive", name, description.kind,
                     description.period, owner.label())
            self.hierarchy.heard_now(self.schema_now(), time.time())
            resume = (description.suspended and description.parent == OPERATOR
                      and SchemaState(description.state).awake)
            self.hierarchy.appeared(name, SchemaKind(description.kind), description.period,
                                    description.params, tuple(description.requires), resume)
        return owner
