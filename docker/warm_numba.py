"""Fill numba's cache at image build time, so no container compiles kernels when it starts
(the planner's first field would otherwise take ~20 s on a small machine).

Run with the same NUMBA_CACHE_DIR the containers use; the cache is keyed by the source
files' paths and modification times, which the image keeps.
"""

from __future__ import annotations

import time

from jde_runtime.wire.keys import Keys
from navigation import lookahead, vicinity
from navigation.gradient import warm_up
from simulator.engine import SimConfig, Simulation, reset_request


def main() -> None:
    began = time.perf_counter()
    warm_up()
    vicinity.warm_up()
    lookahead.warm_up()
    simulation = Simulation(SimConfig(), Keys("warmup"), lambda _key, _message: None)
    reply = simulation.configure(reset_request("small"))
    if not reply.ok:
        raise SystemExit(f"warm_numba: {reply.error}")
    for _ in range(20):  # enough physics steps for a laser scan
        simulation.step()
    print(f"numba kernels compiled in {time.perf_counter() - began:.1f} s")


if __name__ == "__main__":
    main()
