"""Range clipping and scan validation semantics (REP 117)."""
import math

import numpy as np
import pytest

from offload_nav.core.scan import ScanError, check_scan, clip_ranges, sanitize_ranges

INF = float("inf")


def test_clip_turns_readings_at_or_beyond_limit_into_inf():
    r = np.array([0.5, 1.19, 1.2, 1.21, 11.0, INF, -INF, np.nan], dtype=np.float32)
    out = clip_ranges(r, 1.2)
    assert out[0] == pytest.approx(0.5) and out[1] == pytest.approx(1.19)
    assert np.all(np.isposinf(out[2:6]))
    assert np.isneginf(out[6]) and np.isnan(out[7])
    assert out.dtype == np.float32
    assert np.all(out[np.isfinite(out)] < 1.2)


def test_clip_does_not_modify_input():
    r = np.array([5.0], dtype=np.float32)
    clip_ranges(r, 1.0)
    assert r[0] == 5.0


def test_sanitize_makes_negative_readings_nan():
    out, n = sanitize_ranges([1.0, -0.5, -INF, 2.0])
    assert n == 1 and math.isnan(out[1]) and np.isneginf(out[2])


def good(**kw):
    args = dict(n_ranges=720, n_intensities=0, angle_min=-math.pi, angle_max=math.pi - 2 * math.pi / 720,
                angle_increment=2 * math.pi / 720, range_min=0.15, range_max=12.0)
    args.update(kw)
    return args


def test_consistent_scan_passes():
    check_scan(**good())
    check_scan(**good(n_intensities=720))


@pytest.mark.parametrize("kw,match", [
    (dict(n_ranges=0), "empty"),
    (dict(n_ranges=700), "describe"),
    (dict(n_ranges=10 ** 6), "more than"),
    (dict(angle_increment=0.0), "angle_increment is 0"),
    (dict(angle_min=float("nan")), "angle_min"),
    (dict(range_max=0.1), "range_max"),
    (dict(range_min=-1.0), "range_min"),
    (dict(n_intensities=3), "intensities"),
])
def test_inconsistent_scans_are_named(kw, match):
    with pytest.raises(ScanError, match=match):
        check_scan(**good(**kw))
