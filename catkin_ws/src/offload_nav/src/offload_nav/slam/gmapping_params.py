"""gmapping's ``~param`` names on grid_slam (ROS-free, so the table is unit-tested and documented).

A user who swaps ``slam_gmapping`` for ``grid_slam`` keeps the launch file: every gmapping parameter
whose meaning grid_slam has is translated onto grid_slam's own name (:data:`MAPPING`); one it cannot
honour is dropped with a warning naming it (:data:`NOT_HONOURED`). A name neither grid_slam's nor
gmapping's stays an error (``from_mapping`` refuses it with the known names).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable, Mapping

from offload_nav.core.params import ConfigError


@dataclass(frozen=True)
class Translation:
    """gmapping ``name`` becomes grid_slam's ``ours`` with value ``convert(value)``."""
    ours: str
    note: str
    convert: Callable[[Any], Any] = lambda v: v


def _number(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ConfigError(f"gmapping parameter '{name}' = {value!r}: expected a finite number")
    return float(value)


def _rad_to_deg(value: Any) -> float:
    return math.degrees(_number("angularUpdate", value))


MAPPING: dict[str, Translation] = {
    "map_update_interval": Translation("map_update_interval", "same meaning (s between two maps)"),
    "base_frame": Translation("base_frame", "same meaning"),
    "odom_frame": Translation("odom_frame", "same meaning"),
    "map_frame": Translation("map_frame", "same meaning"),
    "occ_thresh": Translation("occ_thresh", "same meaning (trinary map: occupied when p > occ_thresh)"),
    "particles": Translation("particles", "particle count (method rbpf; icp and graph have none)"),
    "delta": Translation("resolution", "map cell size, m"),
    "maxUrange": Translation("max_usable_range", "beams are cropped to this range: farther ones clear "
                                                 "free space up to it and mark nothing"),
    "linearUpdate": Translation("keyframe_distance", "m of travel between two scans inserted into the map "
                                                     "(keyframes; every scan is still matched)"),
    "angularUpdate": Translation("keyframe_angle_deg", "rotation between two keyframes (rad -> deg)",
                                 _rad_to_deg),
}
"""gmapping name -> grid_slam name. xmin/ymin/xmax/ymax are translated together (see :func:`translate`)."""

EXTENT_NAMES = ("xmin", "ymin", "xmax", "ymax")

NOT_HONOURED: dict[str, str] = {
    "maxRange": "each scan's own range_max is the sensor range",
    "throttle_scans": "every scan is used (see ~process_all for a log)",
    "temporalUpdate": "keyframes come with travel and rotation only",
    "transform_publish_period": "map -> odom goes out at ~tf_rate (Hz)",
    "tf_delay": "map -> odom goes out at ~tf_rate (Hz)",
    "resampleThreshold": "the rbpf's resampling is set in config/slam_rbpf.ini (resample_threshold)",
    "minimumScore": "matches are judged by config/slam_<method>.ini (min_goodness)",
    "srr": "the rbpf's motion noise is set in config/slam_rbpf.ini (noise_*)",
    "srt": "the rbpf's motion noise is set in config/slam_rbpf.ini (noise_*)",
    "str": "the rbpf's motion noise is set in config/slam_rbpf.ini (noise_*)",
    "stt": "the rbpf's motion noise is set in config/slam_rbpf.ini (noise_*)",
    "sigma": "scan matching is MRPT's ICP, not gmapping's matcher",
    "kernelSize": "scan matching is MRPT's ICP, not gmapping's matcher",
    "lstep": "scan matching is MRPT's ICP, not gmapping's matcher",
    "astep": "scan matching is MRPT's ICP, not gmapping's matcher",
    "iterations": "scan matching is MRPT's ICP, not gmapping's matcher",
    "lsigma": "scan matching is MRPT's ICP, not gmapping's matcher",
    "ogain": "scan matching is MRPT's ICP, not gmapping's matcher",
    "lskip": "every beam is used",
    "llsamplerange": "no likelihood sampling around the match",
    "llsamplestep": "no likelihood sampling around the match",
    "lasamplerange": "no likelihood sampling around the match",
    "lasamplestep": "no likelihood sampling around the match",
}
"""gmapping names grid_slam has no counterpart for: dropped with a warning saying why."""


def is_gmapping_name(name: str) -> bool:
    return name in MAPPING or name in NOT_HONOURED or name in EXTENT_NAMES


@dataclass
class Translated:
    params: dict
    """The parameters in grid_slam's names (the gmapping ones translated, ours untouched)."""
    mapped: list
    """One line per translated gmapping name: ``name -> ours = value (note)``."""
    ignored: list
    """One line per gmapping name not honoured: ``name: why``."""


def translate(params: Mapping[str, Any], source: str) -> Translated:
    """grid_slam's parameters from ``params`` that may use gmapping's names.

    A gmapping name and grid_slam's own name for the same thing both given is a ConfigError (which one
    wins would be a guess), unless the names are the same (map_update_interval, particles, frames).
    """
    same = {k for k, t in MAPPING.items() if t.ours == k}
    out = {k: v for k, v in params.items() if not is_gmapping_name(k) or k in same}
    mapped, ignored = [], []
    for name, value in params.items():
        if name in NOT_HONOURED:
            ignored.append(f"{name}: not honoured ({NOT_HONOURED[name]})")
            continue
        t = MAPPING.get(name)
        if t is None or t.ours == name:
            continue
        if t.ours in params:
            raise ConfigError(f"{source}: gmapping parameter '{name}' and parameter '{t.ours}' both set; "
                              f"'{name}' means '{t.ours}': set one")
        out[t.ours] = t.convert(value)
        mapped.append(f"{name} -> {t.ours} = {out[t.ours]!r} ({t.note})")
    given = [n for n in EXTENT_NAMES if n in params]
    if given:
        if "map_size" in params:
            raise ConfigError(f"{source}: gmapping parameters {given} and parameter 'map_size' both set; "
                              "they mean the initial map extent: set one")
        values = [abs(_number(n, params[n])) for n in given]
        # the grid starts centred on the origin and grows anyway, as gmapping's does
        out["map_size"] = 2.0 * max(values)
        mapped.append(f"{'/'.join(given)} -> map_size = {out['map_size']!r} (initial square extent around "
                      "the origin, m; the map grows beyond it)")
    return Translated(out, mapped, ignored)
