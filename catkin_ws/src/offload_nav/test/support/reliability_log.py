"""Figures of the reliability suite: each reliability test records what it did, the summary adds them up.

A test calls ``record(<its name>, inputs=..., faults=..., runs=..., crashes=..., lost=...)`` after it has
measured those counts (and asserted on them): malformed inputs tried, faults injected, runs completed,
crashes (nodes or processes that died when they should not have), episodes or checkpoints lost. The
records go, one JSON line each, to the file named by ``$OFFLOAD_NAV_RELIABILITY_LOG`` (set by
tools/run_tests.sh; also inherited by the rostest nodes, which run as child processes); without it,
``record`` does nothing and the test still asserts. ``summary(path)`` totals a log.

The graph checks, which run as scripts, import it as ``support.reliability_log`` with the test folder put
on ``sys.path`` first.
"""
from __future__ import annotations

import json
import os
from pathlib import Path

ENV = "OFFLOAD_NAV_RELIABILITY_LOG"
FIELDS = ("inputs", "faults", "runs", "crashes", "lost")
LABELS = {"inputs": "malformed inputs tried", "faults": "faults injected", "runs": "runs completed",
          "crashes": "crashes", "lost": "episodes or checkpoints lost"}


def record(test: str, **counts: int) -> None:
    """Appends one record; ``counts`` keys are FIELDS (missing ones count 0)."""
    unknown = set(counts) - set(FIELDS)
    if unknown:
        raise ValueError(f"reliability_log.record: unknown field(s) {sorted(unknown)}; use {FIELDS}")
    path = os.environ.get(ENV)
    if not path:
        return
    line = json.dumps({"test": test, **{k: int(counts.get(k, 0)) for k in FIELDS}}) + "\n"
    # one O_APPEND write per record: lines from concurrent processes never interleave
    fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
    try:
        os.write(fd, line.encode())
    finally:
        os.close(fd)


def summary(path: str | Path) -> tuple[dict[str, int], dict[str, dict[str, int]]]:
    """(totals per field, per-test totals) of a log; unreadable lines raise ValueError naming the line."""
    totals = {k: 0 for k in FIELDS}
    per_test: dict[str, dict[str, int]] = {}
    for n, line in enumerate(Path(path).read_text().splitlines(), 1):
        if not line.strip():
            continue
        try:
            rec = json.loads(line)
            name = str(rec["test"])
            values = {k: int(rec.get(k, 0)) for k in FIELDS}
        except (ValueError, KeyError, TypeError) as exc:
            raise ValueError(f"{path}:{n}: not a reliability record ({exc})") from exc
        row = per_test.setdefault(name, {k: 0 for k in FIELDS})
        for k, v in values.items():
            row[k] += v
            totals[k] += v
    return totals, per_test


def module_tally(test: str, counts: dict):
    """A module-scoped autouse pytest fixture recording ``counts`` (a dict of FIELDS the module's tests
    and helpers add to) once the module's tests are done, with its failed tests counted as crashes (a
    fuzz or bad-input test fails on a crash or a silently wrong result). Use at module level:
    ``COUNTS = dict.fromkeys(FIELDS, 0); _tally = module_tally("name", COUNTS)``."""
    import pytest

    @pytest.fixture(scope="module", autouse=True)
    def _tally(request):
        failed = request.session.testsfailed
        yield counts
        record(test, **{**counts, "crashes": counts.get("crashes", 0) + request.session.testsfailed - failed})
    return _tally
