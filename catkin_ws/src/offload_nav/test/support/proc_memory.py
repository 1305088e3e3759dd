"""Resident memory of a process (Linux /proc), for the memory tests and benches."""
from __future__ import annotations

import ctypes
import os

PAGE = os.sysconf("SC_PAGE_SIZE")


def rss_bytes(pid: int | str = "self", trim: bool = False) -> int:
    """Resident set size of process ``pid``, bytes. ``trim`` (own process only): first return free heap
    pages to the system (glibc malloc_trim), so freed memory does not count as growth."""
    if trim and pid == "self":
        try:
            ctypes.CDLL("libc.so.6").malloc_trim(0)
        except (OSError, AttributeError):     # not glibc
            pass
    with open(f"/proc/{pid}/statm") as fh:
        return int(fh.read().split()[1]) * PAGE
