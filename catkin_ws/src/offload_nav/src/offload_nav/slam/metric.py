"""The relations metric of Kuemmerle et al., "On measuring the accuracy of SLAM algorithms" (2009).

Ground truth is a set of relations ``(t1, t2, delta*)``: the pose at time t2 in the frame of the pose at
time t1. An estimated trajectory gives ``delta = x1^-1 (+) x2``; the error of a relation is
``e = delta* ^-1 (+) delta`` (``delta (-) delta*``), scored by its translational norm and the absolute
value of its rotation. The score of a trajectory is the mean and standard deviation of both over all
relations. Relation files: one relation a line, ``t1 t2 x y z roll pitch yaw`` (m, rad).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping

import numpy as np

from offload_nav.core.geometry import compose, inverse


@dataclass(frozen=True)
class Relation:
    t1: float
    t2: float
    delta: tuple[float, float, float]


@dataclass(frozen=True)
class RelationScore:
    trans_mean: float
    """Mean translational error, m."""
    trans_std: float
    rot_mean_deg: float
    """Mean absolute rotational error, degrees."""
    rot_std_deg: float
    n: int
    """Relations scored."""
    missing: int
    """Relations whose stamps are not in the trajectory (not scored)."""


def read_relations(path: str | Path) -> list[Relation]:
    """Reads a ``.relations`` file; a malformed line is an error naming the file and line."""
    out = []
    with open(path, "rt") as f:
        for lineno, line in enumerate(f, 1):
            tok = line.split()
            if not tok or tok[0].startswith("#"):
                continue
            try:
                if len(tok) != 8:
                    raise ValueError(f"{len(tok)} fields, expected 8 (t1 t2 x y z roll pitch yaw)")
                v = [float(t) for t in tok]
                if not all(math.isfinite(x) for x in v):
                    raise ValueError("non-finite value")
            except ValueError as exc:
                raise ValueError(f"{path}:{lineno}: bad relation: {exc}") from None
            out.append(Relation(t1=v[0], t2=v[1], delta=(v[2], v[3], v[7])))
    if not out:
        raise ValueError(f"{path}: no relations")
    return out


def relation_errors(trajectory: Mapping[float, tuple[float, float, float]],
                    relations: list[Relation], tol: float = 1e-4) -> tuple[np.ndarray, np.ndarray, int]:
    """(translational errors m, rotational errors rad, missing count) of ``relations`` on ``trajectory``.

    ``trajectory`` maps a scan's stamp to its estimated pose; stamps are matched within ``tol`` s.
    """
    stamps = np.array(sorted(trajectory))
    poses = [trajectory[s] for s in stamps]

    def lookup(t):
        i = int(np.searchsorted(stamps, t))
        for j in (i - 1, i):
            if 0 <= j < len(stamps) and abs(stamps[j] - t) <= tol:
                return poses[j]
        return None

    trans, rot, missing = [], [], 0
    for r in relations:
        a, b = lookup(r.t1), lookup(r.t2)
        if a is None or b is None:
            missing += 1
            continue
        est = compose(inverse(a), b)
        e = compose(inverse(r.delta), est)
        trans.append(math.hypot(e[0], e[1]))
        rot.append(abs(e[2]))
    return np.array(trans), np.array(rot), missing


def score(trajectory: Mapping[float, tuple[float, float, float]], relations: list[Relation],
          tol: float = 1e-4) -> RelationScore:
    t, r, missing = relation_errors(trajectory, relations, tol)
    if len(t) == 0:
        raise ValueError("no relation could be scored: the trajectory has none of the relations' stamps")
    return RelationScore(trans_mean=float(t.mean()), trans_std=float(t.std()),
                         rot_mean_deg=float(np.degrees(r.mean())), rot_std_deg=float(np.degrees(r.std())),
                         n=int(len(t)), missing=missing)
