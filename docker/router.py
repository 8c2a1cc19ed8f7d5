"""jde-router: a bare Zenoh router in its own process (the Compose stack's `router` service).

The runtime can host the router itself; a separate router lets the runtime restart without
cutting every other process off, and needs no `zenohd` binary or image.
"""

from __future__ import annotations

import argparse
import sys

from jde_runtime.config.params import node_params
from jde_runtime.plumbing.process import (
    set_realtime,
    setup_logging,
    startup_errors,
    stop_on_signals,
)
from jde_runtime.transport.zenoh_session import (
    add_zenoh_arguments,
    open_session,
    settings_from_args,
)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="jde-router",
        description="Host a Zenoh router listening on --router's endpoint (e.g. "
                    "tcp/0.0.0.0:7447 in a container) until SIGINT/SIGTERM.")
    add_zenoh_arguments(parser)
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    args = parser.parse_args(argv)
    log = setup_logging("jde.router", args.verbose)
    stop = stop_on_signals()
    with startup_errors("jde-router"):
        # Every message passes the router: it takes the runtime's real-time priority, as when
        # the runtime hosts it (jde_runtime/config/params.yaml).
        set_realtime(int(node_params("runtime")["realtime_priority"]), log)
        session = open_session(settings_from_args(args, host_router=True), host_router=True)
    with session:
        log.info("Zenoh router listening on %s", args.router)
        stop.wait()
    return 0


if __name__ == "__main__":
    sys.exit(main())
