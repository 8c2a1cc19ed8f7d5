"""SIGINT and SIGTERM end every kind of process promptly and cleanly (no Zenoh hang)."""

from __future__ import annotations

import signal
import time

import pytest

from tests.conftest import wait_until

PROGRAMS = {
    "runtime": ("jde_runtime.transport.runtime_service", "--external-router"),
    "schema": ("jde_runtime.transport.schema_cli", "follow-gradient"),
    "simulator": ("simulator.sim_service", "--map", "small", "--rate", "1"),
}


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
@pytest.mark.parametrize("program", sorted(PROGRAMS))
def test_signal_stops_process(processes, observer, program, signum):
    module, *args = PROGRAMS[program]
    if program == "schema":
        processes.start("runtime", "jde_runtime.transport.runtime_service", "--external-router")
    process = processes.start(program, module, *args)
    if program == "schema":
        wait_until(lambda: "follow-gradient" in observer.alive_schemas(), 20.0,
                   what="the schema to announce itself")
    else:
        started = {"runtime": "runtime up", "simulator": "simulating robot"}[program]
        wait_until(lambda: started in processes.log(program), 20.0, interval=0.1,
                   what=f"{program} to start")
        time.sleep(0.5)
    process.send_signal(signum)
    code = process.wait(10)  # the bound: a Zenoh hang at exit would run into it
    assert code == 0, processes.log(program)[-2000:]
    assert "Traceback" not in processes.log(program)
