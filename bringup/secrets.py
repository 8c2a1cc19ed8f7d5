"""``jde secrets DIR``: one credential per role, the router's users and its ACL.

Writes DIR (mode 0700) with ``<role>.env`` for every role, ``users.txt`` and ``router.json5``
(see :mod:`jde_runtime.security.credentials`). Then ``jde up --secrets DIR`` runs every
process under its own role, and ``docker compose`` takes the same files as its secrets.

Exit status: 0 written, 2 bad input (nothing written).
"""

from __future__ import annotations

import sys

from jde_runtime.security import acl
from jde_runtime.security.credentials import create
from operator_tools.command_line import OneLineParser


def build_parser() -> OneLineParser:
    parser = OneLineParser(
        prog="jde secrets",
        description="Create a credentials directory for the secure stack: one Zenoh user and "
                    f"password per role ({', '.join(acl.roles())}) as DIR/ROLE.env "
                    "(JDE_ZENOH_USER=, JDE_ZENOH_PASSWORD=), the router's users file "
                    "(users.txt) and a zenohd configuration with the ACL "
                    "(router.json5). Every file is mode 0600 and the directory 0700; a file "
                    "that group or others can read is refused wherever it is read.",
        epilog="then: jde up --secrets DIR | JDE_ZENOH_CREDENTIALS=DIR/operator.env jde-ctl "
               "... | docker compose up (JDE_SECRETS=DIR)")
    parser.add_argument("directory", metavar="DIR", help="directory to create or fill")
    parser.add_argument("--schemas", default="", metavar="NAME,...",
                        help="extra schema roles (custom schemas started with jde-schema NAME "
                             "--class ...); each may use only its own keys")
    parser.add_argument("--force", action="store_true",
                        help="replace the credentials DIR already holds (every password "
                             "changes)")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    extra = tuple(name.strip() for name in args.schemas.split(",") if name.strip())
    try:
        written = create(args.directory, extra, force=args.force)
    except (ValueError, OSError) as error:
        print(f"jde secrets: error: {error}", file=sys.stderr)
        return 2
    roles = sorted(p.stem for p in written if p.suffix == ".env")
    print(f"wrote {len(written)} files to {args.directory} (mode 0600): "
          f"{', '.join(roles)} credentials, users.txt, router.json5")
    print(f"run: jde up --secrets {args.directory}    (each process under its own role)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
