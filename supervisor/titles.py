"""What each process of the stack shows in ``ps aux``, ``pgrep -f`` and ``top -c``: the
command that would start it alone (``jde-schema vff --router … --robot …``, ``jde-sim …``),
not the command line of the zygote it was forked from or of ``supervisor.guarded``."""

from __future__ import annotations

import functools
import shlex
from importlib.metadata import entry_points


@functools.cache
def _scripts() -> dict[str, str]:
    """Installed command → module of its ``main``, reversed (module → command)."""
    found: dict[str, str] = {}
    for script in sorted(entry_points(group="console_scripts"), key=lambda ep: ep.name):
        if script.attr == "main":
            found.setdefault(script.module, script.name)
    return found


def command_title(module: str, args: tuple[str, ...] | list[str]) -> str:
    """``module``'s installed command (``python -m module`` when it has none) and ``args``,
    quoted as a shell would need them."""
    command = _scripts().get(module)
    head = [command] if command else ["python", "-m", module]
    return shlex.join([*head, *args])
