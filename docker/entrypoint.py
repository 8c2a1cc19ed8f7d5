"""The image's entrypoint: hand the container's secrets to user ``jde`` privately, then run
the command as ``jde``.

A Compose file secret is a read-only bind mount of the host's file under /run/secrets/,
with the host's owner and mode 0600 (outside Swarm, Compose ignores a secret's uid/gid/mode),
so ``jde`` cannot read it. Started as root, this copies every file of /run/secrets/ to
/run/jde/ (a directory of mode 0700 owned by ``jde``, each file 0600), drops to ``jde`` and
exec's the command. The processes then find their credentials by path
(``JDE_ZENOH_CREDENTIALS``, ``JDE_ZENOH_USERS``): no password is ever in an environment.

Started as any other user (``docker run --user``), it runs the command unchanged.
"""

from __future__ import annotations

import os
import pwd
import sys
import tempfile
from pathlib import Path

SECRETS = Path("/run/secrets")
PRIVATE = Path("/run/jde")
USER = "jde"


def hand_over(secrets: Path, private: Path, uid: int, gid: int) -> list[Path]:
    """Copy each file of ``secrets`` into ``private`` (0700, owned by uid:gid), mode 0600 and
    owned by uid:gid; a copy appears whole (written aside, then renamed). Returns the copies."""
    private.mkdir(mode=0o700, exist_ok=True)
    os.chown(private, uid, gid)
    os.chmod(private, 0o700)
    copies = []
    for source in sorted(secrets.iterdir()) if secrets.is_dir() else []:
        if not source.is_file():
            continue
        target = private / source.name
        # A unique name of mode 0600: a health check's entrypoint may copy at the same time.
        descriptor, partial = tempfile.mkstemp(dir=private, prefix=f".{source.name}.")
        with os.fdopen(descriptor, "wb") as handle:
            handle.write(source.read_bytes())
        os.chown(partial, uid, gid)
        os.replace(partial, target)
        copies.append(target)
    return copies


def drop_to(user: str) -> None:
    """Become ``user`` (its groups, gid, uid: in that order, while still allowed to)."""
    entry = pwd.getpwnam(user)
    os.initgroups(user, entry.pw_gid)
    os.setgid(entry.pw_gid)
    os.setuid(entry.pw_uid)
    os.environ["HOME"] = entry.pw_dir


def main(argv: list[str]) -> int:
    if not argv:
        print("usage: entrypoint.py COMMAND [ARG...]", file=sys.stderr)
        return 2
    if os.geteuid() == 0:
        entry = pwd.getpwnam(USER)
        hand_over(SECRETS, PRIVATE, entry.pw_uid, entry.pw_gid)
        drop_to(USER)
    try:
        os.execvp(argv[0], argv)
    except OSError as error:
        print(f"entrypoint: cannot run {argv[0]}: {error.strerror}", file=sys.stderr)
        return 127


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
