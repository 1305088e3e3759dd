"""The training CLI on the real env: a short run writes every output, and starting it again resumes."""
import csv

import numpy as np

from offload_nav.cli.train import main
from offload_nav.offload import mdp
from offload_nav.offload.baselines import make_policy


def test_short_training_run_writes_outputs_and_resumes(tmp_path):
    out = tmp_path / "run"
    args = ["--algo", "ddqn", "--env", "OffloadNav-OpenRoom-v0", "--steps", "40", "--warm-start", "1",
            "--max-episode-time", "12", "--out", str(out), "--quiet"]
    assert main(args) == 0
    for name in ("episodes.csv", "reward_curve.png", "checkpoint.pt", "policy.pt", "policy.ts", "run.json"):
        assert (out / name).stat().st_size > 0, name
    rows = list(csv.DictReader(open(out / "episodes.csv")))
    assert rows[0]["phase"] == "warm_start" and any(r["phase"] == "train" for r in rows)
    policy = make_policy(str(out / "policy.pt"))
    obs = np.zeros(mdp.STATE_SIZE, np.float32)
    assert policy.act(obs) in (0, 1)
    scores, reason = policy.explain(obs)
    assert len(scores) == 2 and "ddqn" in reason
    before = (out / "policy.pt").read_bytes()
    # the same command again: the finished checkpoint is picked up, nothing is retrained or lost
    assert main(args) == 0
    assert list(csv.DictReader(open(out / "episodes.csv"))) == rows
    assert make_policy(str(out / "policy.pt")).model.q_values(obs).tolist() == policy.model.q_values(obs).tolist()
    assert len(before) > 0
