"""One set of SLAM defaults for every scanner: 180-, 270- and 360-degree fields of view, 180 to
1440 beams, 4 to 80 m of range, and the no-return conventions of real logs (+inf, range_max, 0, NaN).

A numpy ray caster renders scans of a 10 x 8 m room with two boxes; a virtual robot drives a loop in it
with odometry that drifts in heading (2.5 m mean error, 5 m at the end). Every method, with its shipped
ini and nothing set per scanner, must stay within 0.1 m of the truth on average and end within 0.15 m
(measured: 0.002-0.03 m mean, 0.001-0.05 m at the end).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from offload_nav.core.geometry import compose, inverse
from offload_nav.slam.grid_slam import METHODS, GridSlam, SlamConfig

ROOM = [(0, 0, 10, 0), (10, 0, 10, 8), (10, 8, 0, 8), (0, 8, 0, 0)]
BOXES = [(3.0, 3.0, 1.0, 0.6), (5.8, 4.2, 0.5, 1.0)]    # x, y, width, height: inside the loop


def segments() -> np.ndarray:
    segs = list(ROOM)
    for x, y, w, h in BOXES:
        segs += [(x, y, x + w, y), (x + w, y, x + w, y + h), (x + w, y + h, x, y + h), (x, y + h, x, y)]
    return np.array(segs, dtype=float)


SEGS = segments()

# name: (field of view deg, beams, range_max m, how "no return" is written)
SCANNERS = {
    "sick_180deg_180beams_80m_max": (180.0, 180, 80.0, "range_max"),
    "hokuyo_270deg_1080beams_30m_inf": (270.0, 1080, 30.0, "inf"),
    "lidar_360deg_1440beams_12m_zero": (360.0, 1440, 12.0, "zero"),
    "cheap_360deg_360beams_4m_nan": (360.0, 360, 4.0, "nan"),
}


def geometry(fov_deg: float, beams: int) -> tuple[float, float]:
    fov = math.radians(fov_deg)
    if fov_deg >= 360.0:
        return -math.pi, 2 * math.pi / beams
    return -fov / 2, fov / (beams - 1)


def cast(pose, fov_deg, beams, range_max, no_return, rng) -> np.ndarray:
    amin, inc = geometry(fov_deg, beams)
    x, y, yaw = pose
    ang = yaw + amin + inc * np.arange(beams)
    d = np.stack([np.cos(ang), np.sin(ang)], axis=1)
    a, e = SEGS[:, :2], SEGS[:, 2:] - SEGS[:, :2]
    w = a - np.array([x, y])
    cross = lambda u, v: u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]
    den = cross(d[:, None, :], e[None, :, :])
    with np.errstate(divide="ignore", invalid="ignore"):
        t = cross(w[None, :, :], e[None, :, :]) / den
        u = cross(w[None, :, :], d[:, None, :]) / den
    ok = (np.abs(den) > 1e-12) & (t > 1e-9) & (u >= 0) & (u <= 1)
    r = np.where(ok, t, np.inf).min(axis=1)
    r = r + rng.normal(0.0, 0.01, beams) * np.isfinite(r)
    far = ~(r < range_max)
    r[far] = {"inf": np.inf, "range_max": range_max, "zero": 0.0, "nan": np.nan}[no_return]
    return r.astype(np.float32)


def loop_path(step=0.08):
    """A loop around the boxes, twice (a revisit), heading along the path."""
    pts = []
    for t in np.arange(0.0, 4 * math.pi, step / 3.0):
        pts.append((5.0 + 3.5 * math.cos(t), 4.0 + 2.6 * math.sin(t)))
    out = []
    for (x0, y0), (x1, y1) in zip(pts[:-1], pts[1:]):
        out.append((x0, y0, math.atan2(y1 - y0, x1 - x0)))
    return out


def run(method: str, scanner: str):
    fov, beams, rmax, no_return = SCANNERS[scanner]
    amin, inc = geometry(fov, beams)
    rng = np.random.default_rng(7)
    kw = dict(particles=5) if method == "rbpf" else {}
    slam = GridSlam(SlamConfig(method=method, origin_at_odom=False, **kw))
    path = loop_path()
    odom = [(0.0, 0.0, 0.0)]
    for prev, cur in zip(path[:-1], path[1:]):
        inc_true = compose(inverse(prev), cur)
        noisy = (inc_true[0] * (1 + rng.normal(0, 0.02)), inc_true[1] + rng.normal(0, 0.002),
                 inc_true[2] + rng.normal(0, 0.003) + 0.004)          # + a heading drift of 0.05 rad/m
        odom.append(compose(odom[-1], noisy))
    for k, (p, o) in enumerate(zip(path, odom)):
        slam.process(cast(p, fov, beams, rmax, no_return, rng), amin, inc, 0.05, rmax, o, 0.1 * k)
    start = path[0]
    est = np.array([compose(start, tuple(row[1:4])) for row in slam.trajectory()])
    dead = np.array([compose(start, compose(inverse(odom[0]), o)) for o in odom])
    truth = np.array(path)
    return slam, est, dead, truth


@pytest.mark.parametrize("scanner", list(SCANNERS))
@pytest.mark.parametrize("method", METHODS)
def test_defaults_map_any_scanner(method, scanner):
    slam, est, dead, truth = run(method, scanner)
    err = np.hypot(*(est[:, :2] - truth[:, :2]).T)
    odo = np.hypot(*(dead[:, :2] - truth[:, :2]).T)
    assert np.isfinite(est).all()
    assert odo.mean() > 1.0                                       # the drift the SLAM has to undo
    assert err[-1] < 0.15, f"{method} {scanner}: final {err[-1]:.3f} m vs odometry {odo[-1]:.3f} m"
    assert err.mean() < 0.1, f"{method} {scanner}: mean {err.mean():.3f} m vs odometry {odo.mean():.3f} m"
    g = slam.grid()
    assert (g.known & (g.probability > 0.65)).sum() > 100      # walls
    assert (g.known & (g.probability < 0.35)).sum() > 1000     # free space
