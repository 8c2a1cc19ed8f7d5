"""The supervisor's word for the processes it starts: a one-time token per launch.

Liveliness cannot tell two processes with one name apart, and the runtime kept the first one
that described itself until the name's token went. A session holding a schema role's stolen
password, holding the name's token and answering its describe query when the real process
died, thus kept the dead process the owner: every restart was refused as an impostor, and the
supervisor gave up (a permanent denial of service from one password). A voucher that is the
same for every launch (an HMAC of the name) does not heal that either: one copy of it, read
once from a child's environment, vouches for the attacker for ever.

So the supervisor (``jde up --secrets``, ``jde-eval --secrets``), as it starts each schema:

* draws a fresh random token, writes it to a private 0600 file the child alone is told of
  (``JDE_VOUCHER_FILE``, a path: the token itself is never in an environment), which the child
  reads and deletes at start (:func:`take_voucher`), and puts it in its description, answered
  only to the runtime;
* writes the token's SHA-256 as the name's *current launch* in its registry, a 0700 directory
  the runtime is told of (``JDE_VOUCHES``), and removes it as soon as the child has ended.

The runtime (:class:`VouchRegistry`, jde_runtime/security/ownership.py) takes a process as
vouched for only when its token is the name's current launch and no other process presented it
first; a vouched process takes the name from any other owner (jde_runtime/security/identity.py);
a name the supervisor launches is owned by a vouched process or by nobody; and an owner whose
launch has ended is released at once (its process is gone, whoever still holds its liveliness
token).
"""

from __future__ import annotations

import contextlib
import hashlib
import hmac
import os
import secrets
import shutil
import tempfile
from collections.abc import Iterable
from pathlib import Path

VOUCHER_FILE_ENV = "JDE_VOUCHER_FILE"  # a schema's: the path of its launch's token
VOUCHES_ENV = "JDE_VOUCHES"  # the runtime's: the supervisor's registry of current launches
EXIT_REFUSED = 3  # jde-schema's status when the runtime refused it: another one owns the name
_LAUNCHES, _TOKENS, _NAMES = "launches", "tokens", "names"


def digest(token: str) -> str:
    """What the registry keeps of a token (the registry alone vouches for nobody)."""
    return hashlib.sha256(token.encode()).hexdigest()


def take_voucher() -> str:
    """This process's token: its file read and deleted, the path removed from the
    environment (no child inherits it, and nobody reads the token after this)."""
    path = os.environ.pop(VOUCHER_FILE_ENV, "")
    if not path:
        return ""
    try:
        token = Path(path).read_text().strip()
    except OSError:
        return ""  # (a token taken already: this process is vouched for by nobody)
    with contextlib.suppress(OSError):
        os.unlink(path)
    return token


class Vouchers:
    """The supervisor's side: a token per launch of each of ``names``, and the registry that
    the process named ``reader`` (the runtime) is told of."""

    def __init__(self, names: Iterable[str], reader: str) -> None:
        self.names = frozenset(names)
        self.reader = reader
        self.directory = Path(tempfile.mkdtemp(prefix="jde-vouches-"))  # mode 0700
        for sub in (_LAUNCHES, _TOKENS):
            (self.directory / sub).mkdir(mode=0o700)
        _write_private(self.directory / _NAMES, "".join(f"{n}\n" for n in sorted(self.names)))
        self._launched: dict[str, str] = {}  # name → the digest of its current launch

    def launch(self, name: str) -> dict[str, str]:
        """The environment of a new launch of ``name`` (empty for a name not vouched for)."""
        if name == self.reader:
            return {VOUCHES_ENV: str(self.directory)}
        if name not in self.names:
            return {}
        token = secrets.token_hex(16)
        path = self.directory / _TOKENS / f"{name}.{secrets.token_hex(4)}"
        _write_private(path, token)
        self._launched[name] = digest(token)
        _write_private(self.directory / _LAUNCHES / name, self._launched[name])
        return {VOUCHER_FILE_ENV: str(path)}

    def ended(self, name: str) -> None:
        """``name``'s current launch has ended: the runtime releases its owner."""
        if self._launched.pop(name, None) is not None:
            with contextlib.suppress(OSError):
                os.unlink(self.directory / _LAUNCHES / name)

    def close(self) -> None:
        shutil.rmtree(self.directory, ignore_errors=True)


class VouchRegistry:
    """The runtime's side: read the supervisor's current launches (no registry: nobody is
    vouched for, and the first process under a name owns it, as for processes started by
    hand)."""

    def __init__(self, directory: str | None) -> None:
        self._launches = Path(directory) / _LAUNCHES if directory else None
        self._names = frozenset(_read(Path(directory) / _NAMES).split() if directory else ())
        self._taken: dict[str, str] = {}  # digest → the instance that presented it first

    @classmethod
    def from_environment(cls) -> VouchRegistry:
        return cls(os.environ.get(VOUCHES_ENV))

    def manages(self, name: str) -> bool:
        """Whether the supervisor launches ``name``: only a vouched process then owns it."""
        return name in self._names

    def current(self, name: str) -> str | None:
        """The digest of ``name``'s current launch (None: none running)."""
        return _read(self._launches / name) or None if self._launches is not None else None

    def vouches(self, name: str, token: str, instance: str) -> bool:
        """Whether ``token`` is ``name``'s current launch's and ``instance`` presented it
        first (a copy presented by anyone else vouches for nobody)."""
        current = self.current(name)
        if not token or current is None or not hmac.compare_digest(digest(token), current):
            return False
        return self._taken.setdefault(current, instance) == instance

    def ended(self, name: str, token: str) -> bool:
        """Whether the launch ``token`` vouched for has ended (its process is gone)."""
        return bool(token) and self._launches is not None and self.current(name) != digest(token)


def _read(path: Path) -> str:
    try:
        return path.read_text().strip()
    except OSError:
        return ""


def _write_private(path: Path, text: str) -> None:
    """Create ``path`` with mode 0600 from the start, replacing it atomically."""
    temporary = path.with_name(path.name + ".new")
    descriptor = os.open(temporary, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(descriptor, "w") as handle:
        handle.write(text)
    os.replace(temporary, path)
