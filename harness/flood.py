"""An attacker process for the security tests: puts PAYLOAD_MB-sized messages on one key, back
to back, for SECONDS, with whatever credentials its environment holds (JDE_ZENOH_USER /
JDE_ZENOH_PASSWORD), then prints ``puts N mean S`` and exits. With ``--queries`` it asks KEY
as fast as it can instead (not waiting for the replies) and prints ``queries N answered M``.

usage: python -m harness.flood KEY PAYLOAD_MB SECONDS [--queries]   (env JDE_ROUTER, ...)
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import zenoh

from jde_runtime.transport.zenoh_session import RELIABLE_DELIVERY, ZenohSettings, open_session


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="flood", description=__doc__.splitlines()[0])
    parser.add_argument("key")
    parser.add_argument("megabytes", type=int)
    parser.add_argument("seconds", type=float)
    parser.add_argument("--queries", action="store_true", help="query KEY instead")
    args = parser.parse_args(argv)
    settings = ZenohSettings(router=os.environ["JDE_ROUTER"],
                             user=os.environ.get("JDE_ZENOH_USER"),
                             password=os.environ.get("JDE_ZENOH_PASSWORD"))
    payload = bytes(args.megabytes * 1024 * 1024)
    durations = []
    with open_session(settings, wait_s=20) as session:
        print("flooding", flush=True)
        if args.queries:
            return query_flood(session, args.key, args.seconds)
        deadline = time.monotonic() + args.seconds
        while time.monotonic() < deadline:
            started = time.perf_counter()
            session.put(args.key, payload, congestion_control=RELIABLE_DELIVERY)
            durations.append(time.perf_counter() - started)
    print(f"puts {len(durations)} mean {sum(durations) / max(1, len(durations)):.3f}",
          flush=True)
    return 0


def query_flood(session: zenoh.Session, key: str, seconds: float) -> int:
    answered = []
    asked = 0
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        session.get(key, handler=lambda reply: answered.append(reply.ok is not None),
                    timeout=1.0)
        asked += 1
    time.sleep(1.0)  # the last replies
    print(f"queries {asked} answered {sum(answered)}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
