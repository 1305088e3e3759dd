"""Files that survive a kill: atomic writes, append-only logs, and the resumable CSV log. No ROS, no torch.

Every file the package writes goes through :func:`atomic_write`: the bytes go to a temp file in the
target's directory, are flushed and fsync'ed, and ``os.replace`` puts them in place. A process killed
at any moment (SIGKILL included) leaves either the previous file or the new one, never a mix; a
leftover ``.<name>.*.tmp`` is ignored.

Logs that grow by a line per result (``episodes.csv``, ``trajectories.jsonl``) are appended and
fsync'ed line by line; a kill can only tear the last line, which :func:`drop_torn_tail` cuts when the
log is opened again (:class:`CsvLog`).
"""
from __future__ import annotations

import csv
import io
import json
import os
import tempfile
from pathlib import Path
from typing import Any, BinaryIO, Callable, Iterable, Optional, Sequence


def current_umask() -> int:
    """The process's umask, read without changing it (os.umask would, for every thread, for a moment)."""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def atomic_write(path: str | os.PathLike, write: Callable[[BinaryIO], Any]) -> Path:
    """Calls ``write(fh)`` on a temp file beside ``path`` and renames it to ``path`` once complete."""
    path = Path(path)
    directory = path.parent if str(path.parent) else Path(".")
    directory.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=directory, prefix=f".{path.name}.", suffix=".tmp")
    try:
        # mkstemp makes the file 0600: give it the mode a plain open() would (policies, maps, results
        # are read by other users and by the install space)
        os.fchmod(fd, 0o666 & ~current_umask())
        with os.fdopen(fd, "wb") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
    try:  # make the rename itself durable
        dfd = os.open(directory, os.O_RDONLY)
        try:
            os.fsync(dfd)
        finally:
            os.close(dfd)
    except OSError:
        pass
    return path


def write_bytes_atomic(path: str | os.PathLike, data: bytes) -> Path:
    return atomic_write(path, lambda fh: fh.write(data))


def write_text_atomic(path: str | os.PathLike, text: str) -> Path:
    return write_bytes_atomic(path, text.encode("utf-8"))


def save_figure_atomic(fig, path: str | os.PathLike, **savefig_kwargs) -> Path:
    """A matplotlib figure saved as PNG (the format is not guessed from the temp file's name)."""
    savefig_kwargs.setdefault("format", "png")
    return atomic_write(path, lambda fh: fig.savefig(fh, **savefig_kwargs))


def append_line(path: str | os.PathLike, line: str) -> None:
    """Appends one line (a newline is added) and fsyncs it: a kill tears at most this line."""
    with open(path, "a") as fh:
        fh.write(line + "\n")
        fh.flush()
        os.fsync(fh.fileno())


def append_jsonl(path: str | os.PathLike, obj: Any) -> None:
    append_line(path, json.dumps(obj))


def drop_torn_tail(path: str | os.PathLike) -> bool:
    """Cuts a last line a kill left half-written (no newline yet); True when it did."""
    path = Path(path)
    if not path.exists():
        return False
    with open(path, "rb+") as fh:
        data = fh.read()
        if not data or data.endswith(b"\n"):
            return False
        fh.truncate(data.rfind(b"\n") + 1)
        fh.flush()
        os.fsync(fh.fileno())
    return True


class CsvLog:
    """An append-only CSV file with a header, resumable after a kill.

    Opening it cuts a torn last line; with ``keep`` (a predicate on rows as dicts), rows it rejects are
    dropped by rewriting the file atomically (a resumed run that will play them again); with
    ``fresh`` the file starts over. :attr:`dropped` counts what was removed (a torn line counts one). A
    file whose header lacks some of ``fields`` (an older version's) gets them, empty (:attr:`migrated`).
    """

    def __init__(self, path: str | os.PathLike, fields: Sequence[str], keep: Optional[Callable[[dict], bool]] = None,
                 fresh: bool = False):
        self.path, self.fields = Path(path), list(fields)
        self.dropped, self.migrated = 0, False
        if fresh or not self.path.exists() or self.path.stat().st_size == 0:
            write_text_atomic(self.path, self._lines([]))
            return
        self.dropped = int(drop_torn_tail(self.path))
        self.migrated = self._migrate()
        if keep is not None:
            rows = self.rows()
            kept = [r for r in rows if None not in r.values() and keep(r)]
            if len(kept) != len(rows):
                self.dropped += len(rows) - len(kept)
                write_text_atomic(self.path, self._lines(kept))

    def _migrate(self) -> bool:
        """A file of an older version, whose header lacks some of ``fields`` (and has no other), is
        rewritten atomically with the new header, its rows' new fields empty; True when it was."""
        with open(self.path, newline="") as fh:
            header = next(csv.reader(fh), [])
        if header == self.fields or not set(header) < set(self.fields):
            return False
        write_text_atomic(self.path, self._lines(self.rows()))
        return True

    def _lines(self, rows: Iterable[dict]) -> str:
        buf = io.StringIO()
        w = csv.DictWriter(buf, fieldnames=self.fields, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)
        return buf.getvalue()

    def rows(self) -> list[dict]:
        if not self.path.exists():
            return []
        with open(self.path, newline="") as fh:
            return list(csv.DictReader(fh))

    def append(self, row: dict) -> None:
        """One row (missing fields empty), fsync'ed."""
        buf = io.StringIO()
        csv.writer(buf).writerow(["" if row.get(k) is None else row.get(k) for k in self.fields])
        with open(self.path, "a", newline="") as fh:
            fh.write(buf.getvalue())
            fh.flush()
            os.fsync(fh.fileno())
