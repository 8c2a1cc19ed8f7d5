"""An attacker process for the security tests: puts PAYLOAD_MB-sized messages on one key, back
to back, for SECONDS, with whatever credentials its environment holds (JDE_ZENOH_USER /
JDE_ZENOH_PASSWORD), then prints ``puts N mean S`` and exits.

usage: python -m harness.flood KEY PAYLOAD_MB SECONDS   (env JDE_ROUTER, credentials)
"""

from __future__ import annotations

import argparse
import os
import sys
import time

from jde_runtime.zenoh_session import RELIABLE_DELIVERY, ZenohSettings, open_session


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="flood", description=__doc__.splitlines()[0])
    parser.add_argument("key")
    parser.add_argument("megabytes", type=int)
    parser.add_argument("seconds", type=float)
    args = parser.parse_args(argv)
    settings = ZenohSettings(router=os.environ["JDE_ROUTER"],
                             user=os.environ.get("JDE_ZENOH_USER"),
                             password=os.environ.get("JDE_ZENOH_PASSWORD"))
    payload = bytes(args.megabytes * 1024 * 1024)
    durations = []
    with open_session(settings, wait_s=20) as session:
        print("flooding", flush=True)
        deadline = time.monotonic() + args.seconds
        while time.monotonic() < deadline:
            started = time.perf_counter()
            session.put(args.key, payload, congestion_control=RELIABLE_DELIVERY)
            durations.append(time.perf_counter() - started)
    print(f"puts {len(durations)} mean {sum(durations) / max(1, len(durations)):.3f}",
          flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
