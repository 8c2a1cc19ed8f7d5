"""``jde``: the user command, a small dispatcher over its subcommands.

``jde up ...`` (and anything that is not another subcommand) goes to :mod:`services.up`;
the others are listed in :data:`COMMANDS` as ``name → (module, help)`` and imported only when
used.
"""

from __future__ import annotations

import importlib
import sys

COMMANDS = {
    "secrets": ("services.secrets", "create the credentials of every role (secure stack)"),
}
DEFAULT = ("services.up", "start the whole stack locally (runtime, simulator, schemas)")


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] in COMMANDS:
        module, _ = COMMANDS[argv[0]]
        return int(importlib.import_module(module).main(argv[1:]) or 0)
    if not argv or argv[0] in ("-h", "--help"):
        lines = [f"  {'up':<10} {DEFAULT[1]}"]
        lines += [f"  {name:<10} {text}" for name, (_, text) in COMMANDS.items()]
        print("usage: jde COMMAND [options]   (jde COMMAND --help for each)\n\njde-nav user "
              "commands:\n" + "\n".join(lines))
        return 0 if argv else 2
    return int(importlib.import_module(DEFAULT[0]).main(argv) or 0)


if __name__ == "__main__":
    sys.exit(main())
