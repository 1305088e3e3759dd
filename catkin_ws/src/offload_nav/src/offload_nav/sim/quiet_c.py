"""Keeps pybullet's own console lines off the terminal.

pybullet's C extension prints ``pybullet build time: ...`` when it is imported and ``argv[0]=`` when a
client connects, with C stdio on the process's file descriptors 1 and 2, where Python's
``redirect_stdout`` cannot reach. :func:`bullet_chatter_dropped` points those descriptors at a
temporary file around such a call and puts back everything but those lines (a failure's own output
included), so nothing else said in the meantime is lost.
"""
from __future__ import annotations

import contextlib
import ctypes
import os
import sys
import tempfile
from typing import Iterator

CHATTER = (b"pybullet build time:", b"argv[0]=")
"""Starts of the lines pybullet prints on import and on connect: dropped."""


def _flush_all() -> None:
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (AttributeError, ValueError, OSError):   # closed or replaced streams: nothing to flush
            pass
    try:
        ctypes.CDLL(None).fflush(None)    # C stdio's buffers, before the descriptors move back
    except (OSError, AttributeError):
        pass


def kept_lines(text: bytes) -> bytes:
    """``text`` without pybullet's :data:`CHATTER` lines."""
    return b"".join(line for line in text.splitlines(keepends=True) if not line.lstrip().startswith(CHATTER))


@contextlib.contextmanager
def bullet_chatter_dropped() -> Iterator[None]:
    """Runs the block with descriptors 1 and 2 in a temporary file; afterwards writes what it printed,
    but for pybullet's chatter, to standard error (also when the block raises)."""
    _flush_all()
    try:
        saved = (os.dup(1), os.dup(2))
    except OSError:          # no descriptors 1 / 2 (a daemon): nothing to silence
        yield
        return
    with tempfile.TemporaryFile() as tmp:
        os.dup2(tmp.fileno(), 1)
        os.dup2(tmp.fileno(), 2)
        try:
            yield
        finally:
            _flush_all()
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            for fd in saved:
                os.close(fd)
            tmp.seek(0)
            rest = kept_lines(tmp.read())
            if rest:
                os.write(2, rest)
