"""The training CLI on the real env: a short run writes every output, and starting it again resumes."""
import csv
from dataclasses import replace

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
            "--max-episode-time", "12", "--out", str(out), "--quiet", "--allow-untrained"]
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
            "--max-episode-time", "8", "--envs", "2", "--out", str(out), "--quiet", "--allow-untrained"]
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
            "--max-episode-time", "6", "--envs", "2", "--checkpoint-interval", "10", "--out", str(out), "--quiet",
            "--allow-untrained"]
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


# --- saying what the run did ------------------------------------------------------------------------
SHORT = ["--env", "OffloadNav-OpenRoom-v0", "--steps", "40", "--warm-start", "1", "--max-episode-time", "6",
         "--quiet"]


def learning_starts_at(monkeypatch, learning_starts, **more):
    """dqn.yaml's learning_starts (and more) replaced, so that a 40-step run can learn or not."""
    from offload_nav.cli import train as train_cli
    config = train_cli.trainer_config
    monkeypatch.setattr(train_cli, "trainer_config", lambda args: replace(
        config(args), **({"learning_starts": learning_starts, **more} if args.algo != "ppo" else {})))


@pytest.mark.parametrize("algo,steps,envs,need,name", [("ddqn", 300, 1, 1000, "learning_starts"),
                                                       ("dqn", 999, 1, 1000, "learning_starts"),
                                                       ("ppo", 100, 1, 512, "n_steps"),
                                                       ("ppo", 512, 3, 513, "n_steps")])
def test_steps_before_the_first_update_are_refused_naming_both_numbers(tmp_path, capsys, algo, steps, envs, need,
                                                                       name):
    out = tmp_path / "run"
    assert main(["--algo", algo, "--steps", str(steps), "--envs", str(envs), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert f"--steps {steps} is below {need}" in err and name in err and "--allow-untrained" in err, err
    assert not out.exists()       # refused before anything is written


def test_steps_reaching_the_first_update_are_not_refused():
    from offload_nav.cli.train import parse_args, refuse_short_run
    assert refuse_short_run(parse_args(["--algo", "ddqn", "--steps", "1000"])) is None
    assert refuse_short_run(parse_args(["--algo", "ppo", "--steps", "512"])) is None
    assert refuse_short_run(parse_args(["--algo", "ppo", "--steps", "100", "--allow-untrained"])) is None


def test_an_allowed_untrained_run_warns_and_says_so_in_the_policy(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["--algo", "ddqn", *SHORT, "--out", str(out), "--allow-untrained"]) == 0
    captured = capsys.readouterr()
    assert "warning: no update in 40 steps" in captured.err and "learning_starts = 1000" in captured.err
    assert "(0 updates)" in captured.out
    extra = torch.load(out / "policy.pt", weights_only=True)["metadata"]["extra"]
    assert extra["untrained"] is True
    assert all(r["loss"] == "" for r in csv.DictReader(open(out / "episodes.csv")))   # no gradient step
    assert not (out / "policy.untrained.pt").exists()


def test_a_run_that_learnt_writes_policy_pt_without_a_warning(tmp_path, capsys, monkeypatch):
    learning_starts_at(monkeypatch, 20)
    out = tmp_path / "run"
    assert main(["--algo", "ddqn", *SHORT, "--out", str(out)]) == 0
    captured = capsys.readouterr()
    assert "warning" not in captured.err
    updates = torch.load(out / "checkpoint.pt", weights_only=True)["counters"]["gradient_steps"]
    assert updates > 0 and f"({updates} updates)" in captured.out
    assert torch.load(out / "policy.pt", weights_only=True)["metadata"]["extra"]["untrained"] is False
    assert any(r["loss"] for r in csv.DictReader(open(out / "episodes.csv")) if r["phase"] == "train")


def test_a_run_that_ended_untrained_without_the_flag_names_its_file_so_and_exits_1(tmp_path, capsys, monkeypatch):
    # passes the --steps check (40 >= 30) but a 20-transition buffer never reaches learning_starts
    learning_starts_at(monkeypatch, 30, buffer_size=20)
    out = tmp_path / "run"
    assert main(["--algo", "ddqn", *SHORT, "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert "warning: no update in 40 steps" in err and "policy.untrained.pt" in err
    assert (out / "policy.untrained.pt").exists() and (out / "policy.untrained.ts").exists()
    assert not (out / "policy.pt").exists() and not (out / "policy.ts").exists()
    meta = torch.load(out / "policy.untrained.pt", weights_only=True)["metadata"]["extra"]
    assert meta["untrained"] is True


def test_a_resumed_run_says_from_which_step_and_a_finished_one_does_nothing(tmp_path, capsys, monkeypatch):
    from offload_nav.cli import train as train_cli
    learning_starts_at(monkeypatch, 20)
    out = tmp_path / "run"
    args = ["--algo", "ddqn", *SHORT, "--checkpoint-interval", "10", "--out", str(out)]
    update = train_cli.Progress.update

    def interrupted(self, info):
        update(self, info)
        if info.global_step >= 25:
            raise KeyboardInterrupt
    monkeypatch.setattr(train_cli.Progress, "update", interrupted)
    with pytest.raises(KeyboardInterrupt):
        main(args)
    done = load_checkpoint(out / "checkpoint.pt")["counters"]
    assert 10 <= done["global_step"] < 40
    monkeypatch.setattr(train_cli.Progress, "update", update)
    capsys.readouterr()
    assert main(args) == 0
    captured = capsys.readouterr()
    assert (f"train: resuming from {out / 'checkpoint.pt'} at step {done['global_step']} of 40 "
            f"(episode {done['episodes']};") in captured.err
    assert f"ddqn resumed at step {done['global_step']}: steps {done['global_step']}-40 in" in captured.out
    policy, rows = (out / "policy.pt").read_bytes(), list(csv.DictReader(open(out / "episodes.csv")))

    def no_episode(self, info):
        raise AssertionError("a finished run played an episode")
    monkeypatch.setattr(train_cli.Progress, "update", no_episode)
    assert main(args) == 0
    captured = capsys.readouterr()
    assert "holds this run, finished (40 steps): nothing to do" in captured.out
    assert "resum" not in captured.err
    assert (out / "policy.pt").read_bytes() == policy            # not rewritten
    assert list(csv.DictReader(open(out / "episodes.csv"))) == rows
