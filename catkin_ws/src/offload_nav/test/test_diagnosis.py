"""Episode reasons and pictures (offload/diagnosis.py): each reason from synthetic per-step records, the
recorder's rise on a map with a known dead end, the picture's pixels, and evaluate's column, pictures and
resume of an older episodes.csv on real short episodes."""
import csv
import math

import numpy as np
import pytest

from offload_nav.core.grid import Grid
from offload_nav.core.png import decode_png
from offload_nav.nav.costmap import Costmap
from offload_nav.offload.diagnosis import (BEST_RGB, GOAL_RGB, PATH_RGB, ROBOT_RGB, PLAN_RGB, REASONS, DiagnosisConfig,
                                           EpisodeRecorder, Snapshot, diagnose, longest_rise, longest_still,
                                           render_episode)


def records(xs, ys=None, dt=1.0, **columns):
    """Per-step records of a robot at xs (ys 0), one a second; other columns constant or per step."""
    ys = [0.0] * len(xs) if ys is None else ys
    out = []
    for i, (x, y) in enumerate(zip(xs, ys)):
        r = {"t": (i + 1) * dt, "x": float(x), "y": float(y), "map_x": float(x), "map_y": float(y),
             "localisation_error": 0.05, "status": "ACTIVE", "nav_reason": "", "collisions": 0,
             "driven": float(sum(abs(b - a) for a, b in zip(xs[:i], xs[1:i + 1]))), "goal_distance": 10.0,
             "plan_length": 11.0, "rise": -0.5}
        for k, v in columns.items():
            r[k] = v[i] if isinstance(v, list) else v
        out.append(r)
    return out


def summary(success=True, time_to_goal=20.0, collisions=0, nav_failed=False, nav_reason="", sim_time=None):
    return {"success": success, "time_to_goal": time_to_goal if success else math.nan, "collisions": collisions,
            "nav_failed": nav_failed, "nav_reason": nav_reason,
            "sim_time": sim_time if sim_time is not None else time_to_goal, "final_goal_distance": 0.3}


MOVING = [0.5 * i for i in range(20)]


def test_a_normal_success_is_ok_and_a_long_one_slow():
    assert diagnose(summary(time_to_goal=20.0), records(MOVING), reference_time=18.0).reason == "ok"
    d = diagnose(summary(time_to_goal=40.0), records(MOVING), reference_time=18.0)
    assert d.reason == "slow" and "40 s" in d.detail and "18 s" in d.detail
    # no reference (no hindsight plan): not judged slow
    assert diagnose(summary(time_to_goal=400.0), records(MOVING)).reason == "ok"
    cfg = DiagnosisConfig(slow_factor=3.0)
    assert diagnose(summary(time_to_goal=40.0), records(MOVING), cfg, reference_time=18.0).reason == "ok"


def test_a_collision_counts_even_in_a_quick_success():
    rec = records(MOVING, collisions=[0] * 7 + [1] * 13)
    d = diagnose(summary(collisions=1), rec, reference_time=18.0)
    assert d.reason == "collision" and "t=8 s" in d.detail


def test_lost_localisation_by_pose_error_or_a_false_arrival():
    err = [0.05] * 10 + [1.4] * 10
    d = diagnose(summary(success=False, sim_time=20.0), records(MOVING, localisation_error=err))
    assert d.reason == "lost_localisation" and "1.40 m" in d.detail
    d = diagnose(summary(success=False, sim_time=20.0), records(MOVING, status=["ACTIVE"] * 19 + ["SUCCEEDED"]))
    assert d.reason == "lost_localisation" and "reported the goal reached" in d.detail
    # within the threshold and no false arrival: a timeout
    d = diagnose(summary(success=False, sim_time=20.0), records(MOVING, localisation_error=0.9))
    assert d.reason == "timeout"


def test_a_sustained_rise_on_the_held_map_is_a_known_dead_end_and_wiggles_are_not():
    rise = [-0.5] * 5 + [0.6] * 5 + [-0.5] * 10          # five steps away from the goal: +3 m
    d = diagnose(summary(success=False, sim_time=20.0), records(MOVING, rise=rise))
    assert d.reason == "known_dead_end" and "+3.0 m" in d.detail and "t=6-10 s" in d.detail
    assert longest_rise(records(MOVING, rise=rise), 0.05) == pytest.approx((3.0, 5, 9))
    # the same rise broken up by steps toward the goal (back-offs, DWA wiggles): no dead end
    broken = [0.6, -0.5] * 10
    assert diagnose(summary(success=False, sim_time=20.0), records(MOVING, rise=broken)).reason == "timeout"
    # rises below step_rise do not count, nor unknown ones
    small = [0.04] * 20
    assert longest_rise(records(MOVING, rise=small), 0.05)[0] == 0.0
    assert longest_rise(records(MOVING, rise=[math.nan] * 20), 0.05)[0] == 0.0
    # a slow success that drove into a known dead end says so, not just slow
    d = diagnose(summary(time_to_goal=40.0), records(MOVING, rise=rise), reference_time=18.0)
    assert d.reason == "known_dead_end"


def test_stuck_when_the_navigator_gives_up_or_the_robot_stands_still():
    d = diagnose(summary(success=False, nav_failed=True, sim_time=20.0,
                         nav_reason="stuck (no valid trajectory) after 6 recoveries"), records(MOVING))
    assert d.reason == "stuck" and d.detail.startswith("stuck (no valid trajectory)")
    d = diagnose(summary(success=False, nav_failed=True, sim_time=20.0,
                         nav_reason="no progress toward the goal for 60 s"), records(MOVING))
    assert d.reason == "stuck"
    still = [0.5 * i for i in range(5)] + [2.0 + 0.01 * i for i in range(20)]   # 20 s within 0.25 m of x=2
    assert longest_still(records(still), 0.25) == pytest.approx((20.0, 4))
    d = diagnose(summary(success=False, sim_time=25.0), records(still))
    assert d.reason == "stuck" and "did not move for 20 s from t=5 s at (2.0, 0.0)" in d.detail
    # a slow success with a long stop: stuck; a shorter stop is only slow
    assert diagnose(summary(time_to_goal=60.0), records(still), reference_time=18.0).reason == "stuck"
    assert diagnose(summary(time_to_goal=60.0), records(still), DiagnosisConfig(still_time=30.0),
                    reference_time=18.0).reason == "slow"


def test_no_path_timeout_and_other_failures():
    d = diagnose(summary(success=False, nav_failed=True, sim_time=20.0, nav_reason="no path: cut off"),
                 records(MOVING, status=["ACTIVE"] * 19 + ["NO_PATH"]))
    assert d.reason == "no_path" and d.detail == "no path: cut off"
    d = diagnose(summary(success=False, sim_time=150.0), records(MOVING))
    assert d.reason == "timeout" and "150 s" in d.detail
    d = diagnose(summary(success=False, nav_failed=True, sim_time=3.0, nav_reason="invalid goal: inside an obstacle"),
                 records(MOVING, status=["ACTIVE"] * 19 + ["FAILED"]))
    assert d.reason == "failed" and "invalid goal" in d.detail


def test_without_records_the_summary_alone_is_judged():
    """The ROS env keeps no records: collisions, the navigator's reason and the timeout still show."""
    assert diagnose(summary(collisions=2)).reason == "collision"
    assert diagnose(summary(success=False, nav_failed=True, nav_reason="stuck (x) after 6 recoveries",
                            sim_time=30.0)).reason == "stuck"
    assert diagnose(summary(success=False, sim_time=150.0)).reason == "timeout"
    assert diagnose(summary()).reason == "ok"
    assert all(diagnose(s).reason in REASONS for s in (summary(), summary(success=False, sim_time=9.0)))


def dead_end_grid():
    """A 10 x 6 m free map with a closed corridor (walls at y 2 and 4, closed at x 8) opening west,
    goal at (1, 0.8) outside it."""
    res = 0.05
    data = np.zeros((120, 200), dtype=np.int8)
    data[40:42, 40:162] = 100        # y = 2.0
    data[80:82, 40:162] = 100        # y = 4.0
    data[40:82, 160:162] = 100       # x = 8.0: the closed end
    return Grid.trusted(data, res, 0.0, 0.0)


def test_the_recorder_measures_the_rise_into_a_known_dead_end():
    grid = dead_end_grid()
    cm = Costmap(grid)
    rec = EpisodeRecorder()
    rec.start((0.0, 0.0, 0.0), (1.0, 0.8), 0.5)
    deeper = [(2.0 + 0.8 * i, 3.0) for i in range(7)]        # down the corridor toward its closed end
    for i, (x, y) in enumerate(deeper):
        stale = np.array([(x, y), (9.0, 3.0), (9.0, 0.8), (1.0, 0.8)])   # made when the end looked open
        rec.record(float(i), (x, y, 0.0), (x, y, 0.0), "ACTIVE", "", 0, 0.8 * i, grid, cm, stale)
    rises = [r["rise"] for r in rec.records]
    assert math.isnan(rises[0]) and all(r > 0.5 for r in rises[1:]), rises
    d = diagnose(summary(success=False, sim_time=7.0), rec.records)
    assert d.reason == "known_dead_end", d
    # the snapshot is the longest detour (remaining plan minus straight line): at the corridor's entry
    detours = [r["plan_length"] - r["goal_distance"] for r in rec.records]
    assert rec.snapshot.step == int(np.argmax(detours)) == 0 and rec.snapshot.best is not None
    assert rec.snapshot.detour == pytest.approx(max(detours))
    # and back out along the plan: every rise negative
    rec.start((0.0, 0.0, 0.0), (1.0, 0.8), 0.5)
    for i, (x, y) in enumerate(reversed(deeper)):
        rec.record(float(i), (x, y, 0.0), (x, y, 0.0), "ACTIVE", "", 0, 0.8 * i, grid, cm, None)
    assert all(r < 0 for r in [r["rise"] for r in rec.records][1:])
    rec.finish(cm)
    assert rec.reference_length == pytest.approx(math.hypot(1.0, 0.8), abs=0.3)
    assert rec.reference_time == pytest.approx(rec.reference_length / 0.5)


def test_the_picture_shows_the_map_the_plans_and_the_path():
    grid = dead_end_grid()
    data = grid.data.copy()
    data[100:, :] = -1                                             # an unknown strip at the top
    grid = Grid.trusted(data, grid.resolution, 0.0, 0.0)
    path = records([2.0 + 0.5 * i for i in range(10)], [3.4] * 10)
    plan = np.array([(6.5, 3.0), (7.5, 3.0)])
    best = np.array([(6.5, 3.0), (1.0, 3.0), (1.0, 0.8)])
    img = render_episode(Snapshot(9, grid, plan, best, 5.0), path, (1.0, 0.8), "title")
    assert img.dtype == np.uint8 and img.ndim == 3 and min(img.shape[:2]) >= 120
    colours = {tuple(c) for c in img.reshape(-1, 3)}
    for c in ((255, 255, 255), (0, 0, 0), (170, 170, 170), PLAN_RGB, BEST_RGB, PATH_RGB):
        assert c in colours, c
    # y up: the goal (y 0.8) below the path (y 3.4), the goal left of the robot
    rows = {c: np.argwhere((img == c).all(axis=2)).mean(axis=0) for c in (GOAL_RGB, PATH_RGB, ROBOT_RGB)}
    assert rows[GOAL_RGB][0] > rows[PATH_RGB][0] and rows[GOAL_RGB][1] < rows[ROBOT_RGB][1]


def test_evaluate_writes_reasons_and_pictures_and_resumes_an_older_csv(tmp_path):
    """Real short episodes: cut at 6 s they time out; each gets its reason and picture; an episodes.csv
    of an older version (without the reason columns) resumes with its rows kept."""
    from offload_nav.cli.evaluate import main
    from offload_nav.offload.evaluation import EPISODE_FIELDS
    out = tmp_path / "eval"
    args = ["--policies", "all-cloud", "--worlds", "dead_end.yaml", "--seeds", "2", "--max-episode-time", "6",
            "--out", str(out), "--quiet"]
    old = [f for f in EPISODE_FIELDS if f not in ("reason", "reason_detail")]
    out.mkdir()
    with open(out / "episodes.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=old)
        w.writeheader()
        w.writerow({f: "" for f in old} | {"split": "train", "policy": "all-cloud", "world": "dead_end.yaml",
                                          "seed": "0", "success": "False", "steps": "6", "sim_time": "6.0"})
    assert main(args) == 0
    rows = list(csv.DictReader(open(out / "episodes.csv")))
    assert [r["seed"] for r in rows] == ["0", "1"]              # seed 0 was done: not played again
    assert rows[0]["reason"] == "" and rows[0]["steps"] == "6"
    assert rows[1]["reason"] == "timeout" and "after 6 s" in rows[1]["reason_detail"], rows[1]
    pic = out / "episodes" / "all-cloud_dead_end_1.png"
    img = decode_png(pic.read_bytes())
    colours = {tuple(c) for c in img.reshape(-1, 3)}
    assert (0, 0, 0) in colours and (255, 255, 255) in colours and PLAN_RGB in colours
    assert not (out / "episodes" / "all-cloud_dead_end_0.png").exists()
    import json
    traj = [json.loads(line) for line in open(out / "trajectories.jsonl")]
    assert traj[-1]["diagnosis"]["reason"] == "timeout" and len(traj[-1]["steps"]) == 6
    # --no-pictures: reasons, no pictures
    out2 = tmp_path / "eval2"
    assert main(args[:-3] + ["--out", str(out2), "--no-pictures", "--quiet"]) == 0
    rows = list(csv.DictReader(open(out2 / "episodes.csv")))
    assert [r["reason"] for r in rows] == ["timeout", "timeout"] and not (out2 / "episodes").exists()


def test_a_bad_diagnosis_file_is_refused_naming_the_field(tmp_path, capsys):
    from offload_nav.cli.evaluate import parse_args
    bad = tmp_path / "d.yaml"
    bad.write_text("slow_factor: 0.5\n")
    with pytest.raises(SystemExit):
        parse_args(["--diagnosis", str(bad)])
    assert "slow_factor" in capsys.readouterr().err
