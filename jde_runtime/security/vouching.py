"""The supervisor's word for the processes it starts: a schema's *voucher*.

Liveliness cannot tell two processes with one name apart, and the runtime kept the first one
that described itself until the name's token went. A session holding a schema role's stolen
password, holding the name's token and answering its describe query when the real process
died, thus kept the dead process the owner: every restart was refused as an impostor, and the
supervisor gave up (a permanent denial of service from one password). Now the supervisor
(``jde up --secrets``, ``jde-eval --secrets``) hands each schema it starts a voucher, an HMAC
of the schema's name keyed with the runtime's own password (which only the supervisor and the
runtime hold, never a schema's ``.env`` file), in ``JDE_VOUCHER``; the schema puts it in its
description, answered only to the runtime. A vouched process takes the name from an owner
that is not vouched, or from a vouched owner that no longer answers (its restart); a process
without a voucher never displaces one (jde_runtime/security/identity.py, :class:`Owners`).
"""

from __future__ import annotations

import hashlib
import hmac
import os

VOUCHER_ENV = "JDE_VOUCHER"
EXIT_REFUSED = 3  # jde-schema's status when the runtime refused it: another one owns the name
_CONTEXT = b"jde-nav voucher\0"


def voucher(key: str, name: str) -> str:
    """The voucher of schema ``name`` under ``key`` (the runtime's password)."""
    return hmac.new(key.encode(), _CONTEXT + name.encode(), hashlib.sha256).hexdigest()


def vouched(key: str | None, name: str, given: str) -> bool:
    """Whether ``given`` is ``name``'s voucher (False without a key: nobody vouches)."""
    return bool(key and given) and hmac.compare_digest(voucher(key, name), given)


def take_voucher() -> str:
    """This process's voucher, removed from the environment (no child inherits it)."""
    return os.environ.pop(VOUCHER_ENV, "")
