"""The operator's corrections log: what the operator overrode, and what came of it. No ROS, no torch.

A JSONL file, one record per line, each line written with one ``write`` on an ``O_APPEND`` descriptor
and fsync'ed, so a log torn by a kill keeps every complete line (a torn last line is skipped with a
warning when read, and the next append starts on a fresh line). Two kinds of record::

    {"type": "correction", "id": "c-1734480000-0", "time": 12.0, "wall_time": 1734480000.1,
     "world": "dead_end.yaml", "episode": "dead_end.yaml/3", "source": "ros" | "simulated",
     "state_names": [...], "state": [...], "policy": "offload_ddqn",
     "policy_action": 1, "policy_scores": [0.1, 0.4], "operator_action": 0,
     "action_names": ["robot", "cloud"], "reason": "near the network edge"}
    {"type": "outcome", "id": "c-1734480000-0", "reward": -0.12, "collisions": 0,
     "next_state": [...] | null, "done": false}

A *correction* is a decision step on which an operator override held and disagreed with the policy
(the state vector, the policy's action and scores, the operator's action, time and world). Its
*outcome* (the step's reward when known, collisions during the step, the next state) is appended once
the step is over, under the same ``id``. :func:`read_corrections` joins them: the learning side
(``train --feedback``) reads :class:`Feedback` samples.
"""
from __future__ import annotations

import itertools
import json
import math
import os
import sys
import time as _time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Iterable, Optional, Sequence

import numpy as np

CORRECTION, OUTCOME = "correction", "outcome"
_ids = itertools.count()


def new_id() -> str:
    """A correction id unique across processes and runs (pid, wall time, a counter)."""
    return f"c-{os.getpid()}-{int(_time.time() * 1000)}-{next(_ids)}"


@dataclass
class Correction:
    """One overridden decision that disagreed with the policy (see the module docstring)."""
    state: list
    policy_action: int
    operator_action: int
    state_names: list = field(default_factory=list)
    policy_scores: list = field(default_factory=list)
    policy: str = ""
    action_names: list = field(default_factory=list)
    time: float = 0.0
    world: str = ""
    episode: str = ""
    source: str = "ros"
    reason: str = ""
    id: str = field(default_factory=new_id)
    wall_time: float = field(default_factory=_time.time)

    def record(self) -> dict:
        return {"type": CORRECTION, **asdict(self)}


@dataclass
class Outcome:
    """What came of a corrected step: its reward (None when the writer cannot compute it), collisions
    during it, the next state (None when unknown) and whether the episode ended there."""
    id: str
    reward: Optional[float] = None
    collisions: int = 0
    next_state: Optional[list] = None
    done: bool = False

    def record(self) -> dict:
        return {"type": OUTCOME, **asdict(self)}


def _clean(obj):
    """JSON has no NaN or infinity: they are written as null."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, (np.floating, np.integer)):
        return _clean(obj.item())
    if isinstance(obj, np.ndarray):
        return [_clean(v) for v in obj.tolist()]
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    return obj


class CorrectionLog:
    """Appends corrections and outcomes to ``path`` (created with its folder), one atomic line each."""

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)

    def append(self, record: Correction | Outcome | dict) -> None:
        obj = record.record() if hasattr(record, "record") else dict(record)
        line = (json.dumps(_clean(obj), separators=(",", ":")) + "\n").encode("utf-8")
        fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o666)
        try:
            # a line torn by an earlier kill has no newline: start this one on a line of its own
            size = os.fstat(fd).st_size
            if size:
                with open(self.path, "rb") as fh:
                    fh.seek(size - 1)
                    if fh.read(1) != b"\n":
                        line = b"\n" + line
            os.write(fd, line)       # one write on O_APPEND: never interleaved, torn at most by a kill
            os.fsync(fd)
        finally:
            os.close(fd)


@dataclass
class Feedback:
    """A correction joined with its outcome, as the learner reads it."""
    state: np.ndarray
    operator_action: int
    policy_action: int
    reward: Optional[float]
    collisions: int
    next_state: Optional[np.ndarray]
    done: bool
    correction: dict

    @property
    def has_transition(self) -> bool:
        """Reward and next state known: the step can go into a replay buffer as well."""
        return self.reward is not None and self.next_state is not None


class CorrectionLogError(ValueError):
    """A corrections log that cannot be used; names the file (and line) and the problem."""


def _records(path: Path, warn) -> Iterable[tuple[int, dict]]:
    with open(path, "rb") as fh:
        data = fh.read()
    lines = data.split(b"\n")
    for number, raw in enumerate(lines, start=1):
        if not raw.strip():
            continue
        try:
            obj = json.loads(raw.decode("utf-8"))
            if not isinstance(obj, dict) or obj.get("type") not in (CORRECTION, OUTCOME) or "id" not in obj:
                raise ValueError("not a correction or outcome record")
        except (ValueError, UnicodeDecodeError) as exc:
            torn = number == len(lines) and not data.endswith(b"\n")
            warn(f"{path}:{number}: {'torn last line' if torn else 'malformed line'} skipped ({exc})")
            continue
        yield number, obj


def _vector(value, size: Optional[int], where: str) -> np.ndarray:
    try:
        x = np.asarray(value, dtype=np.float32).reshape(-1)
    except (TypeError, ValueError):
        raise CorrectionLogError(f"{where}: not a vector of numbers: {value!r}") from None
    if size is not None and x.shape[0] != size:
        raise CorrectionLogError(f"{where}: {x.shape[0]} values, the state here has {size}")
    if not np.isfinite(x).all():
        raise CorrectionLogError(f"{where}: not finite: {x.tolist()}")
    return x


def read_corrections(paths: Sequence[str | os.PathLike], *, state_size: Optional[int] = None,
                     n_actions: Optional[int] = None, state_names: Optional[Sequence[str]] = None,
                     warn=None) -> list[Feedback]:
    """Every correction of ``paths`` with its outcome (reward None, no next state when none was logged).

    Malformed and torn lines are skipped with a warning naming file and line (``warn``, default stderr).
    A correction whose state does not fit ``state_size`` / ``state_names`` or whose operator action is not
    in ``range(n_actions)`` raises :class:`CorrectionLogError` naming file and line: a log of another
    state or action set must not be learnt from silently. A missing file raises it too."""
    warn = warn or (lambda text: print(f"corrections: {text}", file=sys.stderr))
    corrections: dict[str, tuple[str, dict, np.ndarray]] = {}
    outcomes: dict[str, dict] = {}
    for p in paths:
        path = Path(p)
        if not path.is_file():
            raise CorrectionLogError(f"corrections log {path}: no such file")
        for number, obj in _records(path, warn):
            where = f"{path}:{number}"
            if obj["type"] == OUTCOME:
                outcomes[str(obj["id"])] = obj
                continue
            if state_names is not None and obj.get("state_names") and list(obj["state_names"]) != list(state_names):
                raise CorrectionLogError(f"{where}: made for the state {obj['state_names']}, the state here is "
                                         f"{list(state_names)}")
            state = _vector(obj.get("state"), state_size, f"{where} state")
            for key in ("operator_action", "policy_action"):
                a = obj.get(key)
                if not isinstance(a, int) or isinstance(a, bool) or a < 0 or (n_actions is not None and a >= n_actions):
                    raise CorrectionLogError(f"{where}: {key} {a!r} is not one of the {n_actions or '?'} actions")
            corrections[str(obj["id"])] = (where, obj, state)
    out = []
    for cid, (where, obj, state) in corrections.items():
        o = outcomes.get(cid, {})
        reward = o.get("reward")
        nxt = o.get("next_state")
        out.append(Feedback(
            state=state,
            operator_action=int(obj["operator_action"]), policy_action=int(obj["policy_action"]),
            reward=None if reward is None else float(reward), collisions=int(o.get("collisions") or 0),
            next_state=None if nxt is None else _vector(nxt, state_size, f"{where} next_state"),
            done=bool(o.get("done", False)), correction=obj))
    return out
