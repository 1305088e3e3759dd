"""The SLAM's KD-tree (cpp/kd_tree.*) finds what nanoflann's tree and search found before it, bit for bit:
the same nearest point (the same one of several at one distance) and the same squared distance, or none,
for clouds of scattered, gridded (ties and duplicates everywhere) and wall-like points, and bounds from
tight to none. The SLAM's results depend on it: a tie resolved otherwise changed rbpf's ACES run."""
import numpy as np
import pytest

core = pytest.importorskip("offload_nav._slam_core")


def clouds(rng):
    for n in (0, 1, 2, 10, 11, 12, 57, 400, 3000):
        yield f"scattered {n}", (rng.normal(size=(n, 2)) * 5).astype(np.float32)
        yield f"grid {n}", (rng.integers(-20, 20, size=(n, 2)) * 0.05).astype(np.float32)
    t = rng.uniform(0, 40, 5000)
    yield "walls", np.stack([np.round(np.cos(t) * t, 2), np.round(np.sin(t) * t * 0.3, 1)], 1).astype(np.float32)
    yield "one point repeated", np.ones((300, 2), np.float32)
    yield "a line", np.stack([np.linspace(0, 10, 700), np.zeros(700)], 1).astype(np.float32)


@pytest.mark.parametrize("bound", [0.01, 0.09, 4.0, np.inf])
def test_nearest_points_equal_nanoflanns(bound):
    rng = np.random.default_rng(7)
    for name, pts in clouds(rng):
        queries = (rng.normal(size=(600, 2)) * 6).astype(np.float32)
        if len(pts):
            queries[:200] = pts[rng.integers(0, len(pts), 200)]                # on points: exact ties at 0
            queries[200:300] = pts[rng.integers(0, len(pts), 100)] + np.float32(0.025)   # between grid points
        ours, d2 = core.kd_nearest(pts, queries, bound)
        ref, ref_d2 = core.kd_nearest(pts, queries, bound, reference=True)
        np.testing.assert_array_equal(ours, ref, err_msg=f"{name}, bound {bound}: other points")
        np.testing.assert_array_equal(d2, ref_d2, err_msg=f"{name}, bound {bound}: other distances")
        if len(pts):
            found = ours >= 0
            best = ((queries[:, None, :] - pts[None, :, :]) ** 2).sum(-1).min(axis=1)
            assert np.all(best[~found] >= bound * 0.999), name      # none only when nothing lies within
            np.testing.assert_allclose(d2[found], best[found], rtol=1e-5, atol=1e-7, err_msg=name)


def test_bad_shapes_are_refused():
    with pytest.raises(ValueError, match=r"\(N, 2\)"):
        core.kd_nearest(np.zeros((4, 3), np.float32), np.zeros((1, 2), np.float32), 1.0)
