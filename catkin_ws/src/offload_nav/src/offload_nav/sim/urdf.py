"""Reads the joint tree of a URDF (our own robot file): what tf must publish for its fixed links."""
from __future__ import annotations

import os
from dataclasses import dataclass

from defusedxml import ElementTree


@dataclass(frozen=True)
class UrdfJoint:
    name: str
    type: str
    parent: str
    child: str
    xyz: tuple[float, float, float]
    rpy: tuple[float, float, float]


def _floats(text: str | None, what: str) -> tuple[float, float, float]:
    values = tuple(float(v) for v in (text or "0 0 0").split())
    if len(values) != 3:
        raise ValueError(f"{what}: expected 3 numbers, got {text!r}")
    return values  # type: ignore[return-value]


def read_joints(path: str | os.PathLike) -> list[UrdfJoint]:
    root = ElementTree.parse(os.fspath(path)).getroot()
    joints = []
    for j in root.findall("joint"):
        origin = j.find("origin")
        name = j.get("name", "")
        joints.append(UrdfJoint(
            name=name, type=j.get("type", ""),
            parent=j.find("parent").get("link"), child=j.find("child").get("link"),
            xyz=_floats(origin.get("xyz") if origin is not None else None, f"{path}: joint {name} xyz"),
            rpy=_floats(origin.get("rpy") if origin is not None else None, f"{path}: joint {name} rpy")))
    return joints


def joint_to(path: str | os.PathLike, child: str) -> UrdfJoint:
    for j in read_joints(path):
        if j.child == child:
            return j
    raise ValueError(f"{path}: no joint has child link '{child}'")
