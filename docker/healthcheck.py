"""jde-health: exit 0 when one process of the stack is up as seen through the Zenoh router.

Used by the Compose health checks: ``router`` means a session to the router opens;
``runtime``, ``sim`` and ``schema NAME`` mean that process's liveliness token is held, i.e.
it is connected and announced itself; for a schema, also that the runtime does not see it
STALE (awake but no longer iterating: hung). Exit 1 otherwise, with the reason on stderr.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys

from jde_runtime.security.zenoh_security import TlsFiles
from jde_runtime.transport.query import first_valid_reply
from jde_runtime.transport.zenoh_session import (
    add_zenoh_arguments,
    open_session,
    settings_from_args,
)
from jde_runtime.wire.keys import Keys
from jde_runtime.wire.runtime_messages import TreeReply

WAIT_S = 2.0  # s, wall: for the router session and for the liveliness reply


def token_key(keys: Keys, what: str, name: str | None) -> str | None:
    """The liveliness key proving ``what`` is up (None for the router itself)."""
    if what == "runtime":
        return keys.runtime_alive
    if what == "sim":
        return keys.sim_alive
    if what == "schema":
        if not name:
            raise ValueError("schema needs a NAME")
        return keys.schema_alive(name)
    return None


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="jde-health", description=__doc__.splitlines()[0])
    parser.add_argument("what", choices=["router", "runtime", "sim", "schema"])
    parser.add_argument("name", nargs="?", help="schema name (with `schema`)")
    add_zenoh_arguments(parser)
    args = parser.parse_args(argv)
    try:
        settings = settings_from_args(args)
        if not settings.tls.mtls:  # the router's container holds its certificate: not ours
            tls = settings.tls
            settings = dataclasses.replace(settings, tls=TlsFiles(ca=tls.ca,
                                                                  ca_data=tls.ca_data))
        key = token_key(Keys(settings.robot), args.what, args.name)
        session = open_session(settings, wait_s=WAIT_S)
    except (ValueError, ConnectionError) as error:
        print(f"jde-health: {error}", file=sys.stderr)
        return 1
    try:
        if key is None:
            return 0
        if not any(reply.ok is not None
                   for reply in session.liveliness().get(key, timeout=WAIT_S)):
            print(f"jde-health: no liveliness token on {key}", file=sys.stderr)
            return 1
        if args.what == "schema":
            tree = first_valid_reply(session, Keys(settings.robot, settings.user).tree, TreeReply,
                                     timeout=WAIT_S)
            stale = tree is not None and any(info.name == args.name and info.stale
                                             for info in tree.schemas)
            if stale:
                print(f"jde-health: {args.name} is STALE (awake, not iterating)",
                      file=sys.stderr)
                return 1
        return 0
    finally:
        session.close()


if __name__ == "__main__":
    sys.exit(main())
