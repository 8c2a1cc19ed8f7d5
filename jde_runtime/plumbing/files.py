"""Files written whole or not at all: a reader (or a crash, a Ctrl-C, a full disk) never sees
half a results file or half a trace.

The content goes to a temporary file in the target's own directory (the same file system, so
the final rename is atomic), is flushed to disk, then replaces the target with ``os.replace``.
On any failure the temporary file is removed and the old target, if any, stays as it was.
"""

from __future__ import annotations

import contextlib
import os
import secrets
from collections.abc import Iterator
from pathlib import Path


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """A temporary path beside ``path`` to write to (any writer: numpy, Pillow, open); on a
    normal exit it is synced and renamed onto ``path``, on an exception it is deleted.

    The temporary name ends with the target's suffix, so writers that pick a format from the
    extension (or append one, as ``numpy.savez`` does) behave as for the target."""
    target = Path(path)
    temporary = target.with_name(f".{target.name}.{os.getpid()}-{secrets.token_hex(4)}"
                                 f".tmp{target.suffix}")
    try:
        yield temporary
        with open(temporary, "rb+") as written:
            os.fsync(written.fileno())
        os.replace(temporary, target)
    except BaseException:
        with contextlib.suppress(OSError):
            temporary.unlink()
        raise


def write_text_atomic(path: str | os.PathLike[str], text: str) -> None:
    """Replace ``path`` with ``text`` (UTF-8) atomically."""
    # "x": the temporary name is new; its mode follows the umask like any new file's.
    with atomic_path(path) as temporary, open(temporary, "x", encoding="utf-8") as out:
        out.write(text)
