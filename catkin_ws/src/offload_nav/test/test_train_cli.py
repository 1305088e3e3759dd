"""The training CLI on the real env: a short run writes every output, and starting it again resumes."""
import csv

import numpy as np
import pytest
import torch

from offload_nav.agents.checkpoint import load_checkpoint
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


@pytest.mark.parametrize("value", ["0", "-2", "65", "two"])
def test_a_bad_envs_value_exits_2_naming_the_flag(value, capsys, tmp_path):
    with pytest.raises(SystemExit) as exc:
        main(["--envs", value, "--out", str(tmp_path), "--quiet"])
    assert exc.value.code == 2 and "--envs" in capsys.readouterr().err


def test_two_env_training_run_on_the_real_env(tmp_path, capsys):
    out = tmp_path / "run"
    args = ["--algo", "ddqn", "--env", "OffloadNav-OpenRoom-v0", "--steps", "100", "--warm-start", "1",
            "--max-episode-time", "8", "--envs", "2", "--out", str(out), "--quiet"]
    assert main(args) == 0
    rows = list(csv.DictReader(open(out / "episodes.csv")))
    train = [r for r in rows if r["phase"] == "train"]
    assert rows[0]["phase"] == "warm_start" and [int(r["episode"]) for r in train] == list(range(len(train)))
    # both envs' episodes: more steps in finished episodes than one env takes in 50 vector steps
    assert sum(int(r["length"]) for r in train) > 50
    assert all(int(r["global_step"]) % 2 == 0 and int(r["global_step"]) <= 100 for r in train)
    policy = torch.load(out / "policy.pt", weights_only=True)
    assert policy["metadata"]["extra"]["envs"] == 2 and policy["metadata"]["trained_steps"] == 100
    ckpt = load_checkpoint(out / "checkpoint.pt")
    assert ckpt["finished"] and ckpt["counters"]["global_step"] == 100 and ckpt["envs"] == 2
    # the same command again: the finished checkpoint is picked up, nothing is retrained
    assert main(args) == 0
    assert list(csv.DictReader(open(out / "episodes.csv"))) == rows
    # another run's checkpoint in --out is refused with a message, not a traceback
    capsys.readouterr()
    assert main(["--algo", "ppo"] + args[2:]) == 2
    err = capsys.readouterr().err
    assert err.startswith("train: checkpoint") and "'dqn' run" in err


def test_an_interrupted_two_env_run_resumes_from_its_checkpoint(tmp_path, monkeypatch):
    from offload_nav.cli import train as train_cli
    out = tmp_path / "run"
    args = ["--algo", "ddqn", "--env", "OffloadNav-OpenRoom-v0", "--steps", "60", "--warm-start", "1",
            "--max-episode-time", "6", "--envs", "2", "--checkpoint-interval", "10", "--out", str(out), "--quiet"]
    update = train_cli.Progress.update

    def interrupted(self, info):
        update(self, info)
        if info.global_step >= 40:
            raise KeyboardInterrupt   # as a Ctrl-C would, after the periodic checkpoints
    monkeypatch.setattr(train_cli.Progress, "update", interrupted)
    with pytest.raises(KeyboardInterrupt):
        main(args)
    done = load_checkpoint(out / "checkpoint.pt")["counters"]["global_step"]
    assert 10 <= done < 50 and done % 2 == 0     # at a vector step
    monkeypatch.setattr(train_cli.Progress, "update", update)
    assert main(args) == 0
    rows = [r for r in csv.DictReader(open(out / "episodes.csv")) if r["phase"] == "train"]
    assert [int(r["episode"]) for r in rows] == list(range(len(rows)))   # each episode once
    steps = [int(r["global_step"]) for r in rows]
    assert steps == sorted(steps) and any(done < s for s in steps)
    assert torch.load(out / "policy.pt", weights_only=True)["metadata"]["trained_steps"] == 60
