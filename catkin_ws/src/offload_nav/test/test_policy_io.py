"""Policy files: round trip, safe loading (missing, truncated, corrupt, foreign, malicious, wrong
size), the TorchScript export, the policy interface and the inference time of a loaded policy."""
import json
import os
import pickle
import time
import zipfile

import numpy as np
import pytest
import torch

from offload_nav.agents import (ConstantPolicy, DQNAgent, DQNConfig, Policy, PolicyFileError, PPOAgent,
                                PPOConfig, RandomPolicy, TorchPolicy, evaluate_policy, export_torchscript,
                                load_policy, save_policy)
from support.toy_envs import ChainEnv

from support.reliability_log import FIELDS, module_tally

pytestmark = pytest.mark.reliability
COUNTS = dict.fromkeys(FIELDS, 0)
_tally = module_tally("bad_policy_files", COUNTS)

NAMES = [f"s{i}" for i in range(10)]


@pytest.fixture
def dqn_agent():
    return DQNAgent(10, 2, DQNConfig(seed=5), observation_names=NAMES)


@pytest.fixture
def policy_file(tmp_path, dqn_agent):
    return save_policy(tmp_path / "policy.pt", dqn_agent)


def observations(n=50, size=10, seed=0):
    return np.random.default_rng(seed).normal(0.0, 2.0, (n, size)).astype(np.float32)


def test_dqn_round_trip(policy_file, dqn_agent):
    policy = load_policy(policy_file, expected_obs_size=10, expected_n_actions=2,
                         expected_observation_names=NAMES)
    assert isinstance(policy, TorchPolicy) and isinstance(policy, Policy)
    assert (policy.algorithm, policy.output, policy.obs_size, policy.n_actions) == ("ddqn", "q_values", 10, 2)
    assert policy.hidden == (64, 64) and policy.observation_names == NAMES
    for obs in observations():
        np.testing.assert_allclose(policy.q_values(obs), dqn_agent.q_values(obs), rtol=1e-5, atol=1e-6)
        assert policy.act(obs) == dqn_agent.act(obs)
        assert policy.act(obs.tolist()) == policy.act(obs) == policy.act(obs, {"ignored": True})
        np.testing.assert_array_equal(policy.scores(obs), policy.q_values(obs))
    with pytest.raises(TypeError, match="probabilities"):
        policy.probabilities(observations()[0])


def test_the_file_is_plain_tensors_and_json_metadata(policy_file):
    obj = torch.load(policy_file, weights_only=True)
    assert obj["format"] == "offload_nav.policy" and obj["version"] == 1
    meta = obj["metadata"]
    assert json.loads(json.dumps(meta)) == meta
    assert {"algorithm", "obs_size", "n_actions", "hidden", "observation_names", "config"} <= set(meta)
    assert meta["config"]["double"] is True and meta["algorithm"] == "ddqn"
    assert all(isinstance(v, torch.Tensor) for v in obj["state_dict"].values())
    assert sorted(obj["state_dict"]) == ["0.bias", "0.weight", "2.bias", "2.weight", "4.bias", "4.weight"]
    assert [p.name for p in policy_file.parent.iterdir()] == ["policy.pt"]  # no temp file left


def test_ppo_round_trip(tmp_path):
    agent = PPOAgent(10, 3, PPOConfig(seed=2))
    with torch.no_grad():  # a non-uniform policy
        agent.actor.net[-1].weight.normal_(0.0, 1.0, generator=torch.Generator().manual_seed(0))
    policy = load_policy(save_policy(tmp_path / "ppo.pt", agent, extra={"run": "test"}), expected_obs_size=10)
    assert (policy.algorithm, policy.output, policy.hidden, policy.n_actions) == ("ppo", "logits", (64, 32), 3)
    assert policy.metadata["extra"] == {"run": "test"}
    for obs in observations():
        np.testing.assert_allclose(policy.probabilities(obs), agent.probabilities(obs), atol=1e-6)
        assert policy.act(obs) == agent.act(obs)
    with pytest.raises(TypeError, match="Q-values"):
        policy.q_values(observations()[0])


def test_a_loaded_policy_can_be_saved_again(tmp_path, policy_file):
    policy = load_policy(policy_file)
    again = load_policy(save_policy(tmp_path / "again.pt", policy))
    obs = observations()[0]
    np.testing.assert_array_equal(again.q_values(obs), policy.q_values(obs))


def check_error(path, *words, **kwargs):
    COUNTS["inputs"] += 1
    with pytest.raises(PolicyFileError) as err:
        load_policy(path, **kwargs)
    message = str(err.value)
    assert str(path) in message and err.value.path == str(path)
    for w in words:
        assert w in message, message
    return message


def test_missing_empty_truncated_and_corrupt_files(tmp_path, policy_file):
    check_error(tmp_path / "nope.pt", "does not exist")
    check_error(tmp_path, "not a regular file")
    (tmp_path / "empty.pt").write_bytes(b"")
    check_error(tmp_path / "empty.pt", "empty")
    data = policy_file.read_bytes()
    for cut in (len(data) // 2, len(data) - 10, 100):
        (tmp_path / "cut.pt").write_bytes(data[:cut])
        check_error(tmp_path / "cut.pt", "truncated")
    (tmp_path / "garbage.pt").write_bytes(os.urandom(5000))
    check_error(tmp_path / "garbage.pt", "not a torch zip archive")
    # a zip whose member data is damaged (the central directory intact)
    broken = bytearray(data)
    with zipfile.ZipFile(policy_file) as z:
        info = next(i for i in z.infolist() if i.filename.endswith("data.pkl"))
    start = info.header_offset + 30 + len(info.filename) + len(info.extra)
    broken[start:start + 20] = b"\xff" * 20
    (tmp_path / "broken.pt").write_bytes(bytes(broken))
    check_error(tmp_path / "broken.pt", "truncated or corrupt")


def test_foreign_and_tampered_files(tmp_path, policy_file):
    torch.save({"weight": torch.zeros(3)}, tmp_path / "other.pt")
    check_error(tmp_path / "other.pt", "not an offload_nav policy file")
    obj = torch.load(policy_file, weights_only=True)
    obj["metadata"]["hidden"] = [64, 32]
    torch.save(obj, tmp_path / "tampered.pt")
    check_error(tmp_path / "tampered.pt", "weights do not match its metadata")
    obj = torch.load(policy_file, weights_only=True)
    obj["version"] = 99
    torch.save(obj, tmp_path / "future.pt")
    check_error(tmp_path / "future.pt", "version 99")
    obj = torch.load(policy_file, weights_only=True)
    obj["state_dict"]["0.weight"][0, 0] = float("nan")
    torch.save(obj, tmp_path / "nan.pt")
    check_error(tmp_path / "nan.pt", "NaN")


def test_wrong_state_size_is_rejected(policy_file):
    message = check_error(policy_file, "10", "12", expected_obs_size=12)
    assert "state" in message
    check_error(policy_file, "2 actions", expected_n_actions=3)
    check_error(policy_file, "s0", expected_observation_names=["x"] * 10)
    policy = load_policy(policy_file)
    with pytest.raises(ValueError, match="12 values"):
        policy.act(np.zeros(12))
    with pytest.raises(ValueError, match="not finite"):
        policy.act([np.nan] + [0.0] * 9)


class Payload:
    """Unpickling this creates a marker file: code execution."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (open, (self.marker, "w"))


def test_a_pickle_that_would_run_code_is_refused_without_running_it(tmp_path):
    marker = tmp_path / "pwned"
    # the payload is live: an ordinary unpickling runs it
    pickle.loads(pickle.dumps(Payload(marker))).close()
    assert marker.exists()
    marker.unlink()
    # a torch.save zip whose pickle calls open(): refused by the weights-only unpickler
    torch.save({"format": "offload_nav.policy", "version": 1, "state_dict": {"0.weight": Payload(marker)}},
               tmp_path / "evil.pt")
    check_error(tmp_path / "evil.pt", "refused", "nothing was executed")
    assert not marker.exists()
    # a plain pickle (torch's legacy format): never unpickled at all
    with open(tmp_path / "evil.pkl", "wb") as fh:
        pickle.dump({"metadata": Payload(marker)}, fh)
    check_error(tmp_path / "evil.pkl", "not a torch zip archive")
    assert not marker.exists()


@pytest.mark.filterwarnings("ignore:`torch.jit.load` is deprecated:DeprecationWarning")
def test_torchscript_export_gives_the_eager_q_values(tmp_path, dqn_agent):
    path = export_torchscript(tmp_path / "policy.ts", dqn_agent)
    extra = {"metadata.json": ""}
    module = torch.jit.load(str(path), _extra_files=extra)
    assert json.loads(extra["metadata.json"])["observation_names"] == NAMES
    x = torch.from_numpy(observations(200))
    with torch.no_grad():
        eager = dqn_agent.q_net(x)
        scripted = module(x)
    torch.testing.assert_close(scripted, eager, rtol=0, atol=1e-6)
    for row in x[:20]:
        assert module.act(row) == dqn_agent.act(row.numpy())
    # the export of a loaded policy file is the same network
    policy = load_policy(save_policy(tmp_path / "p.pt", dqn_agent))
    module2 = torch.jit.load(str(export_torchscript(tmp_path / "p.ts", policy)))
    with torch.no_grad():
        torch.testing.assert_close(module2(x), eager, rtol=0, atol=1e-6)


def test_inference_is_well_under_half_a_millisecond(policy_file):
    policy = load_policy(policy_file)
    obs = observations(1)[0]
    for _ in range(200):
        policy.act(obs)
    best = float("inf")
    for _ in range(5):
        n = 2000
        t = time.perf_counter()
        for _ in range(n):
            policy.act(obs)
        best = min(best, (time.perf_counter() - t) / n)
    print(f"TorchPolicy.act: {best * 1e3:.4f} ms per decision")
    assert best < 0.2e-3  # typically ~0.01 ms


def test_simple_policies_share_the_interface():
    env = ChainEnv()
    for policy in (ConstantPolicy(0), ConstantPolicy(1), RandomPolicy(2, seed=0)):
        assert isinstance(policy, Policy)
    assert evaluate_policy(env, ConstantPolicy(1), 5).tolist() == [1.0] * 5      # right always reaches the goal
    quit_returns = evaluate_policy(env, ConstantPolicy(0), 20, seed=3)
    assert set(quit_returns.tolist()) <= set(env.quit_rewards.tolist())
    r = RandomPolicy(2, seed=1)
    assert {r.act(None) for _ in range(50)} == {0, 1}


@pytest.mark.parametrize("name", ["offload_ddqn.pt", "offload_dqn.pt", "offload_ppo.pt"])
def test_the_shipped_policy_files_load_and_act(name):
    """The files in models/ stay readable by this code (their format tag and metadata)."""
    from offload_nav.core.paths import package_dir
    from offload_nav.offload import mdp
    from offload_nav.offload.baselines import make_policy
    policy = make_policy(str(package_dir() / "models" / name))
    state = np.full(mdp.STATE_SIZE, 0.5, dtype=np.float32)
    assert policy.act(state) in (mdp.ROBOT, mdp.CLOUD)
    scores, reason = policy.explain(state)
    assert len(scores) == 2 and reason
