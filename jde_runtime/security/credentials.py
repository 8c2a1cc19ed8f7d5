"""Credential files: one per role, private to their owner, refused otherwise.

``jde secrets DIR`` (:func:`create`) writes, in a directory of mode 0700:

* ``<role>.env`` for every role: ``JDE_ZENOH_USER=<role>`` and ``JDE_ZENOH_PASSWORD=…``, read
  by path (``JDE_ZENOH_CREDENTIALS``; a Compose secret is the same file, docker/entrypoint.py);
* ``users.txt``: the router's ``user:password`` dictionary (``JDE_ZENOH_USERS``);
* ``router.json5``: a complete ``zenohd`` configuration (user/password, the ACL of
  :mod:`jde_runtime.security.acl`, the message size limit) for those who run Eclipse's router.

Every file is mode 0600. Whoever reads one of them (:func:`check_private`) refuses it when its
group or others may read it, with a one-line error naming the fix.
"""

from __future__ import annotations

import contextlib
import json
import os
import secrets
import shutil
import stat
import tempfile
from collections.abc import Iterator
from pathlib import Path

from jde_runtime.security import acl
from jde_runtime.wire.keys import check_name

USERS_FILE, ROUTER_CONFIG = "users.txt", "router.json5"


class InsecureFile(ValueError):
    """A credential file (or directory) that group or others can read, or no such file."""


def check_private(path: str | os.PathLike[str], what: str = "credentials file") -> Path:
    """Return ``path`` if it is a file (or directory) only its owner can read or write."""
    path = Path(path)
    try:
        info = path.stat()
    except OSError as error:
        raise InsecureFile(f"cannot read {what} {path}: {error.strerror}") from None
    mode = stat.S_IMODE(info.st_mode)
    if mode & 0o077:
        fix = "700" if path.is_dir() else "600"
        raise InsecureFile(f"refusing {what} {path}: mode {mode:04o} lets group or others "
                           f"read it (chmod {fix} {path})")
    return path


def read_env_file(path: str | os.PathLike[str]) -> dict[str, str]:
    """``KEY=VALUE`` lines of a private env file (blank lines and ``#`` comments ignored)."""
    text = check_private(path).read_text()
    values = {}
    for number, line in enumerate(text.splitlines(), 1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        key, sep, value = line.partition("=")
        if not sep or not key.strip():
            raise ValueError(f"{path}:{number}: expected KEY=VALUE")
        values[key.strip()] = value.strip()
    return values


def role_environment(directory: str | os.PathLike[str], role: str) -> dict[str, str]:
    """``JDE_ZENOH_USER`` and ``JDE_ZENOH_PASSWORD`` of ``role`` from ``DIR/<role>.env``."""
    path = Path(directory) / f"{role}.env"
    values = read_env_file(path)
    if not values.get("JDE_ZENOH_USER") or not values.get("JDE_ZENOH_PASSWORD"):
        raise ValueError(f"{path}: needs JDE_ZENOH_USER= and JDE_ZENOH_PASSWORD= lines")
    return {"JDE_ZENOH_USER": values["JDE_ZENOH_USER"],
            "JDE_ZENOH_PASSWORD": values["JDE_ZENOH_PASSWORD"]}


CREDENTIALS_ENV = "JDE_ZENOH_CREDENTIALS"
"""Names this process's ``<role>.env`` file (mode 0600): how a supervisor hands a child its
password. A password in the environment sits in ``/proc/PID/environ`` for the process's whole
life (root and the same user read it); a path to a private file says nothing."""


def process_credentials() -> tuple[str | None, str | None]:
    """(user, password) of this process: from the file ``JDE_ZENOH_CREDENTIALS`` names, else
    ``JDE_ZENOH_USER`` / ``JDE_ZENOH_PASSWORD`` (a user's shell)."""
    path = os.environ.get(CREDENTIALS_ENV)
    if path:
        values = read_env_file(path)
        return values.get("JDE_ZENOH_USER") or None, values.get("JDE_ZENOH_PASSWORD") or None
    return (os.environ.get("JDE_ZENOH_USER") or None,
            os.environ.get("JDE_ZENOH_PASSWORD") or None)


@contextlib.contextmanager
def credentials_file(user: str, password: str) -> Iterator[dict[str, str]]:
    """The environment that hands a child ``user``'s password through a 0600 file of its own
    (removed when the block ends), and no password of ours."""
    directory = Path(tempfile.mkdtemp(prefix="jde-credentials-"))  # mode 0700
    try:
        path = _write(directory / f"{user}.env",
                      f"JDE_ZENOH_USER={user}\nJDE_ZENOH_PASSWORD={password}\n")
        yield {CREDENTIALS_ENV: str(path)}
    finally:
        shutil.rmtree(directory, ignore_errors=True)


def check_directory(directory: str | os.PathLike[str]) -> Path:
    """The secrets directory, refused when group or others may enter it or read any file in
    it (one leaked file is one role's password: the whole set is checked at once)."""
    path = check_private(directory, "secrets directory")
    for entry in sorted(path.iterdir()):
        if entry.is_file():
            check_private(entry)
    return path


def parse_users(text: str, source: str) -> list[str]:
    """The usernames of a ``user:password`` dictionary; ValueError on a malformed line."""
    users = []
    for number, line in enumerate(text.splitlines(), 1):
        if not line.strip():
            continue
        user, sep, password = line.partition(":")
        if not sep or not password:
            raise ValueError(f"{source}:{number}: expected user:password")
        users.append(check_name(user.strip(), "username"))
    if not users:
        raise ValueError(f"{source}: no user:password line")
    return users


def create(directory: str | os.PathLike[str], extra_schemas: tuple[str, ...] = (),
           force: bool = False) -> list[Path]:
    """Write a fresh credential set (see the module docstring); return the files written.

    Refuses a directory that already holds credentials unless ``force`` (then every
    password changes and the old files are replaced)."""
    directory = Path(directory)
    known = acl.roles()
    roles = list(known) + [check_name(name, "schema name") for name in extra_schemas
                           if name not in known]
    directory.mkdir(mode=0o700, parents=True, exist_ok=True)
    existing = [p for p in directory.iterdir() if p.name.endswith(".env")
                or p.name in (USERS_FILE, ROUTER_CONFIG)]
    if existing and not force:
        raise ValueError(f"{directory} already holds credentials ({existing[0].name}, ...): "
                         "use --force to replace them all")
    os.chmod(directory, 0o700)
    passwords = {role: secrets.token_urlsafe(24) for role in roles}
    written = []
    for role in roles:
        written.append(_write(directory / f"{role}.env",
                              f"# jde-nav credentials of role {role}: keep private\n"
                              f"JDE_ZENOH_USER={role}\nJDE_ZENOH_PASSWORD={passwords[role]}\n"))
    users = "".join(f"{role}:{passwords[role]}\n" for role in roles)
    written.append(_write(directory / USERS_FILE, users))
    zenohd = {
        "mode": "router",
        "listen": {"endpoints": ["tcp/0.0.0.0:7447"]},
        "scouting": {"multicast": {"enabled": False}},
        "transport": {"auth": {"usrpwd": {"dictionary_file": str((directory / USERS_FILE)
                                                                  .resolve())}},
                      "link": {"rx": {"max_message_size": acl.MAX_MESSAGE_BYTES}}},
        "access_control": acl.access_control(roles),
    }
    written.append(_write(directory / ROUTER_CONFIG, json.dumps(zenohd, indent=2) + "\n"))
    return written


def _write(path: Path, text: str) -> Path:
    """Create ``path`` with mode 0600 from the start (never briefly world-readable)."""
    path.unlink(missing_ok=True)
    descriptor = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(descriptor, "w") as handle:
        handle.write(text)
    return path
