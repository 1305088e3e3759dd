"""Learning from an operator's corrections: DQfD's margin loss, PPO's behaviour cloning, --init
fine-tuning, checkpoints with feedback, and `train --feedback/--init` end to end."""
import csv
import json

import numpy as np
import pytest
import torch

from offload_nav.agents import dqn, ppo
from offload_nav.agents.checkpoint import CheckpointError
from offload_nav.agents.dqn import DQNAgent, DQNConfig
from offload_nav.agents.feedback import DemoSet, FeedbackConfig, margin_loss
from offload_nav.agents.policy_io import PolicyFileError, load_policy, save_policy
from offload_nav.agents.ppo import PPOAgent, PPOConfig
from offload_nav.agents.replay import Batch
from offload_nav.core.policy import Policy
from offload_nav.offload import mdp
from offload_nav.offload.corrections import Correction, CorrectionLog, Feedback, Outcome
from support.toy_envs import ContextBanditEnv

# context 2's best arm by the reward is 1 (0.6 against 0.2): the operator will say 0 there
PAYOFF = ((1.0, 0.0), (0.0, 1.0), (0.2, 0.6))
BANDIT_DQN = dict(learning_starts=50, batch_size=32, hidden=[32, 32], learning_rate=2e-3)


def one_hot(i, n=3):
    x = np.zeros(n, np.float32)
    x[i] = 1.0
    return x


def correction(state, operator_action, policy_action=None, reward=None, next_state=None, done=False):
    return Feedback(state=np.asarray(state, np.float32), operator_action=operator_action,
                    policy_action=1 - operator_action if policy_action is None else policy_action,
                    reward=reward, collisions=0,
                    next_state=None if next_state is None else np.asarray(next_state, np.float32),
                    done=done, correction={})


def q_table(agent, n=3):
    return np.array([agent.q_values(one_hot(i, n)) for i in range(n)])


# --- the margin loss ---------------------------------------------------------------------------
def test_margin_loss_is_zero_once_the_operators_action_leads_by_the_margin():
    a_e = torch.tensor([0])
    assert float(margin_loss(torch.tensor([[2.0, 1.0]]), a_e, 0.8)) == 0.0       # leads by 1.0 >= 0.8
    assert float(margin_loss(torch.tensor([[1.8, 1.0]]), a_e, 0.8)) == pytest.approx(0.0, abs=1e-6)  # exactly
    assert float(margin_loss(torch.tensor([[1.5, 1.0]]), a_e, 0.8)) == pytest.approx(0.3)  # 1.0 + 0.8 - 1.5
    assert float(margin_loss(torch.tensor([[1.0, 2.0]]), a_e, 0.8)) == pytest.approx(1.8)  # 2.0 + 0.8 - 1.0
    # three actions, a_E = 2: max(0 + 0.8, 1 + 0.8, 0.5 + 0) - 0.5
    assert float(margin_loss(torch.tensor([[0.0, 1.0, 0.5]]), torch.tensor([2]), 0.8)) == pytest.approx(1.3)
    # a batch is averaged: (0 + 1.8) / 2; margin 0 is the plain "the operator's action is the best"
    q = torch.tensor([[2.0, 1.0], [1.0, 2.0]])
    assert float(margin_loss(q, torch.tensor([0, 0]), 0.8)) == pytest.approx(0.9)
    assert float(margin_loss(q, torch.tensor([0, 1]), 0.0)) == 0.0


def test_margin_loss_pushes_the_operators_action_up_and_the_best_other_down():
    q = torch.tensor([[1.0, 2.0, 0.0]], requires_grad=True)
    margin_loss(q, torch.tensor([0]), 0.8).backward()
    assert q.grad.tolist() == [[-1.0, 1.0, 0.0]]


def test_train_step_adds_weight_times_the_margin_loss_to_the_td_loss():
    g = torch.Generator().manual_seed(0)
    b = Batch(torch.randn(6, 3, generator=g), torch.randint(0, 2, (6,), generator=g), torch.randn(6, generator=g),
              torch.randn(6, 3, generator=g), torch.zeros(6))
    states, actions = torch.eye(3), torch.tensor([0, 1, 0])
    agent = DQNAgent(3, 2, DQNConfig())
    with torch.no_grad():
        q = agent.q_net(b.obs).gather(1, b.actions.unsqueeze(1)).squeeze(1)
        td = torch.nn.functional.smooth_l1_loss(q, agent.td_target(b))
        j_e = margin_loss(agent.q_net(states), actions, 0.8)
    assert float(j_e) > 0
    loss = agent.train_step(b, (states, actions), margin=0.8, weight=2.5)
    assert loss == pytest.approx(float(td + 2.5 * j_e), rel=1e-6)
    assert agent.last_margin_loss == pytest.approx(float(j_e), rel=1e-6)


# --- DQN on a toy env --------------------------------------------------------------------------
def test_without_corrections_the_run_is_the_plain_one():
    """feedback None, an empty list or a FeedbackConfig alone change nothing, weight for weight."""
    def run(**kw):
        agent = dqn.train(ContextBanditEnv(PAYOFF), 200, DQNConfig(**BANDIT_DQN), **kw)
        return agent.q_net.state_dict()
    plain = run()
    for other in (run(feedback=[]), run(feedback_config=FeedbackConfig(weight=3.0, pretrain_steps=7))):
        assert all(torch.equal(plain[k], other[k]) for k in plain)


def test_the_margin_term_wins_on_the_corrected_states_where_the_reward_disagrees():
    env = ContextBanditEnv(PAYOFF)
    plain = dqn.train(env, 400, DQNConfig(**BANDIT_DQN))
    assert [plain.act(one_hot(i)) for i in range(3)] == [0, 1, 1]   # the reward's choice in context 2
    # the operator says 0 in context 2; the step's logged reward is what the env paid for 0 there
    feedback = [correction(one_hot(2), 0, reward=0.2, next_state=one_hot(2), done=True)]
    agent = dqn.train(env, 400, DQNConfig(**BANDIT_DQN), feedback=feedback)
    q = q_table(agent)
    assert [agent.act(one_hot(i)) for i in range(3)] == [0, 1, 0]   # the operator's, the others untouched
    assert q[2, 0] - q[2, 1] > 0.5                                   # near the margin, despite the reward
    np.testing.assert_allclose(q[:2], np.asarray(PAYOFF)[:2], atol=0.15)


class Always(Policy):
    def __init__(self, action):
        self.action, self.calls = action, 0

    def act(self, obs, info=None):
        self.calls += 1
        return self.action


def wrong_policy_file(path, n=3, hidden=(32, 32), action=1):
    """A DQN policy file that always prefers ``action`` (its last layer: zero weights, a biased bias)."""
    agent = DQNAgent(n, 2, DQNConfig(hidden=list(hidden)), [f"context_{i}" for i in range(n)])
    with torch.no_grad():
        agent.q_net.net[-1].weight.zero_()
        agent.q_net.net[-1].bias.copy_(torch.tensor([0.0, 0.0]))
        agent.q_net.net[-1].bias[action] = 0.5
    save_policy(path, agent)
    return path


def test_init_starts_from_the_file_with_little_exploration_and_no_warm_start(tmp_path):
    path = wrong_policy_file(tmp_path / "init.pt")
    policy = load_policy(path)
    infos, warm = [], Always(0)
    # learning_starts beyond the run: no gradient step, so the agent is the file's policy
    agent = dqn.train(ContextBanditEnv(PAYOFF), 30, DQNConfig(**{**BANDIT_DQN, "learning_starts": 1000}),
                      init_policy=path, warm_start_policy=warm, callback=infos.append)
    assert warm.calls == 0 and all(i.phase == "train" for i in infos)
    assert infos[0].epsilon == pytest.approx(FeedbackConfig().fine_tune_start_e)
    for name, tensor in policy.module.state_dict().items():
        assert torch.equal(agent.q_net.net.state_dict()[name], tensor)
        assert torch.equal(agent.target_net.net.state_dict()[name], tensor)
    for i in range(3):
        np.testing.assert_allclose(agent.q_values(one_hot(i)), policy.q_values(one_hot(i)), atol=1e-6)
        assert agent.act(one_hot(i)) == policy.act(one_hot(i)) == 1
    # a TorchPolicy works as well as its path
    agent2 = dqn.train(ContextBanditEnv(PAYOFF), 30, DQNConfig(**{**BANDIT_DQN, "learning_starts": 1000}),
                       init_policy=policy)
    assert torch.equal(agent2.q_net.net[-1].bias, agent.q_net.net[-1].bias)


def test_a_short_fine_tune_from_a_wrong_policy_takes_the_operators_actions(tmp_path):
    path = wrong_policy_file(tmp_path / "init.pt")
    # corrections in contexts 0 and 2: one with its outcome, one without (the margin term only)
    feedback = [correction(one_hot(0), 0, reward=1.0, next_state=one_hot(0), done=True), correction(one_hot(2), 0)]
    agent = dqn.train(ContextBanditEnv(PAYOFF), 300, DQNConfig(**BANDIT_DQN), init_policy=path, feedback=feedback,
                      feedback_config=FeedbackConfig(pretrain_steps=100))
    assert agent.act(one_hot(0)) == 0 and agent.act(one_hot(2)) == 0 and agent.act(one_hot(1)) == 1


def test_pretraining_alone_moves_the_greedy_action_before_any_env_step(tmp_path):
    path = wrong_policy_file(tmp_path / "init.pt")
    feedback = [correction(one_hot(0), 0), correction(one_hot(2), 0)]
    agent = dqn.train(ContextBanditEnv(PAYOFF), 1, DQNConfig(**{**BANDIT_DQN, "learning_starts": 1000}),
                      init_policy=path, feedback=feedback, feedback_config=FeedbackConfig(pretrain_steps=200))
    q = q_table(agent)
    assert agent.act(one_hot(0)) == 0 and agent.act(one_hot(2)) == 0
    assert min(q[0, 0] - q[0, 1], q[2, 0] - q[2, 1]) >= 0.8 - 0.05   # the margin, about reached


def test_an_init_file_that_does_not_fit_is_refused_naming_it(tmp_path):
    env = ContextBanditEnv(PAYOFF)
    cfg = DQNConfig(**BANDIT_DQN)
    with pytest.raises(PolicyFileError, match=r"small\.pt.*hidden layers \[16\]"):
        dqn.train(env, 5, cfg, init_policy=wrong_policy_file(tmp_path / "small.pt", hidden=(16,)))
    with pytest.raises(PolicyFileError, match=r"four\.pt.*4 values"):
        dqn.train(env, 5, cfg, init_policy=wrong_policy_file(tmp_path / "four.pt", n=4))
    ppo_file = tmp_path / "ppo.pt"
    save_policy(ppo_file, PPOAgent(3, 2, PPOConfig(actor_hidden=[32, 32])))
    with pytest.raises(PolicyFileError, match=r"ppo\.pt.*is a ppo policy"):
        dqn.train(env, 5, cfg, init_policy=ppo_file)
    with pytest.raises(PolicyFileError, match=r"init\.pt.*is a ddqn policy"):
        ppo.train(env, 5, PPOConfig(n_steps=16, batch_size=8, actor_hidden=[32, 32]),
                  init_policy=wrong_policy_file(tmp_path / "init.pt"))
    with pytest.raises(PolicyFileError, match=r"missing\.pt.*does not exist"):
        dqn.train(env, 5, cfg, init_policy=tmp_path / "missing.pt")


def test_a_run_with_corrections_resumes_exactly_and_refuses_other_corrections(tmp_path):
    env = ContextBanditEnv(PAYOFF)
    cfg = DQNConfig(**{**BANDIT_DQN, "checkpoint_interval": 20})
    feedback = [correction(one_hot(2), 0, reward=0.2, next_state=one_hot(2), done=True)]
    fc = FeedbackConfig(pretrain_steps=50)   # pretrained once, not again on the resume
    straight = dqn.train(env, 200, cfg, feedback=feedback, feedback_config=fc)
    stopped = dqn.train(env, 200, cfg, feedback=feedback, feedback_config=fc, checkpoint_dir=tmp_path,
                        callback=lambda i: i.episode < 80)
    assert stopped.trained_steps == 81
    with pytest.raises(CheckpointError, match="another config.*feedback"):
        dqn.train(env, 200, cfg, feedback=[correction(one_hot(2), 1)], feedback_config=fc, checkpoint_dir=tmp_path)
    with pytest.raises(CheckpointError, match="another config.*feedback"):
        dqn.train(env, 200, cfg, checkpoint_dir=tmp_path)   # without the corrections
    with pytest.raises(CheckpointError, match="another config.*feedback"):
        dqn.train(env, 200, cfg, feedback=feedback, feedback_config=FeedbackConfig(margin=0.5),
                  checkpoint_dir=tmp_path)
    resumed = dqn.train(env, 200, cfg, feedback=feedback, feedback_config=fc, checkpoint_dir=tmp_path)
    a, b = straight.q_net.state_dict(), resumed.q_net.state_dict()
    assert resumed.trained_steps == 200 and all(torch.equal(a[k], b[k]) for k in a)


def test_demo_set_keeps_every_corrected_step_with_an_outcome():
    feedback = [correction(one_hot(i % 3), 0, reward=float(i), next_state=one_hot(0), done=i % 2 == 0)
                for i in range(5)] + [correction(one_hot(1), 1)]
    demos = DemoSet(feedback, 3)
    assert (demos.n_corrections, demos.n_transitions) == (6, 5)
    assert demos.replay.capacity == 5 and demos.replay.rewards.tolist() == [0, 1, 2, 3, 4]
    assert demos.actions.tolist() == [0, 0, 0, 0, 0, 1]
    rng = np.random.default_rng(0)
    states, actions = demos.sample_states(4, rng)
    assert states.shape == (4, 3) and len(set(map(tuple, states.tolist()))) >= 2
    assert demos.sample_states(64, rng)[0].shape == (6, 3)      # all when fewer than the batch
    assert demos.td_count(64, 0.1) == 6 and demos.td_count(64, 0.0) == 0
    assert DemoSet([correction(one_hot(0), 1)], 3).td_count(64, 0.1) == 0   # no outcome: no transitions


# --- PPO ------------------------------------------------------------------------------------------
PPO_BANDIT = dict(n_steps=64, batch_size=16, actor_hidden=[32, 32], critic_hidden=[32, 32])


def test_ppos_behaviour_cloning_term_moves_the_actor_toward_the_operator():
    env = ContextBanditEnv(PAYOFF)
    feedback = [correction(one_hot(2), 0)]
    plain = ppo.train(env, 640, PPOConfig(**PPO_BANDIT))
    # pretrain_steps 0: only the term in the PPO update moves it
    cloned = ppo.train(env, 640, PPOConfig(**PPO_BANDIT), feedback=feedback,
                       feedback_config=FeedbackConfig(pretrain_steps=0))
    p_plain, p_cloned = plain.probabilities(one_hot(2))[0], cloned.probabilities(one_hot(2))[0]
    assert p_cloned > p_plain + 0.2 and cloned.act(one_hot(2)) == 0
    assert cloned.act(one_hot(0)) == 0   # a context the operator did not touch keeps the reward's choice


def test_ppo_init_loads_the_actor_and_a_fresh_critic(tmp_path):
    source = ppo.train(ContextBanditEnv(PAYOFF), 128, PPOConfig(**PPO_BANDIT, seed=5))
    path = tmp_path / "ppo.pt"
    save_policy(path, source)
    agent = ppo.train(ContextBanditEnv(PAYOFF), 1, PPOConfig(**PPO_BANDIT), init_policy=path)
    fresh = PPOAgent(3, 2, PPOConfig(**PPO_BANDIT))
    for k, v in source.actor.state_dict().items():
        assert torch.equal(agent.actor.state_dict()[k], v)
    for k, v in fresh.critic.state_dict().items():
        assert torch.equal(agent.critic.state_dict()[k], v)
    # with corrections, PPO's pretraining moves the loaded actor before it acts
    tuned = ppo.train(ContextBanditEnv(PAYOFF), 1, PPOConfig(**PPO_BANDIT), init_policy=path,
                      feedback=[correction(one_hot(2), 0)], feedback_config=FeedbackConfig(pretrain_steps=200))
    assert tuned.probabilities(one_hot(2))[0] > 0.9


# --- the command line -------------------------------------------------------------------------------
def cli_state(i, size=mdp.STATE_SIZE):
    return [0.1 * (i + 1)] * size


def write_log(path, n=3, names=mdp.STATE_NAMES, size=mdp.STATE_SIZE, outcomes=2, operator=None):
    """A corrections log of ``n`` corrections (the first ``outcomes`` with an outcome); ``operator``: the
    operator's action on each (default 0)."""
    log = CorrectionLog(path)
    for i in range(n):
        state = cli_state(i, size)
        a = 0 if operator is None else operator[i]
        c = Correction(state=state, policy_action=1 - a, operator_action=a, state_names=list(names),
                       world="open_room.yaml", source="simulated")
        log.append(c)
        if i < outcomes:
            log.append(Outcome(c.id, reward=-0.1, collisions=0, next_state=state, done=False))
    return path


def test_train_cli_with_feedback_and_init_end_to_end(tmp_path, capsys):
    from offload_nav.cli.train import main
    init = tmp_path / "init.pt"
    save_policy(init, DQNAgent(mdp.STATE_SIZE, 2, DQNConfig(seed=3)), observation_names=mdp.STATE_NAMES)
    log = write_log(tmp_path / "corrections.jsonl")
    out = tmp_path / "run"
    args = ["--algo", "ddqn", "--env", "OffloadNav-OpenRoom-v0", "--steps", "20", "--max-episode-time", "6",
            "--feedback", str(log), "--init", str(init), "--out", str(out), "--quiet",
            "--allow-untrained"]
    assert main(args) == 0
    err = capsys.readouterr().err
    assert "3 corrections read from 1 log(s), 2 of them with a logged reward and next state" in err
    run = json.loads((out / "run.json").read_text())
    assert run["feedback"] == [str(log)] and run["init_policy"] == str(init)
    assert (run["feedback_corrections"], run["feedback_transitions"]) == (3, 2)
    extra = torch.load(out / "policy.pt", weights_only=True)["metadata"]["extra"]
    assert (extra["feedback"], extra["feedback_corrections"], extra["feedback_transitions"],
            extra["init_policy"]) == ([str(log)], 3, 2, str(init))
    rows = list(csv.DictReader(open(out / "episodes.csv")))
    assert rows and all(r["phase"] == "train" for r in rows)      # --init: no warm start
    # dqn.yaml's learning_starts is beyond this run (and feedback.yaml has no pretraining): the file's policy
    tuned, start = load_policy(out / "policy.pt"), load_policy(init)
    assert all(torch.equal(tuned.module.state_dict()[k], v) for k, v in start.module.state_dict().items())
    # the same command again resumes (here: the finished run); other corrections are refused
    assert main(args) == 0
    capsys.readouterr()
    other = write_log(tmp_path / "other.jsonl", n=2)
    assert main([a if a != str(log) else str(other) for a in args]) == 2
    assert "another config" in capsys.readouterr().err


def test_train_cli_refuses_a_log_of_another_state_naming_file_and_line(tmp_path, capsys):
    from offload_nav.cli.train import main
    names = list(mdp.STATE_NAMES[:-1]) + ["something_else"]
    log = write_log(tmp_path / "foreign.jsonl", n=1, names=names, outcomes=0)
    assert main(["--env", "OffloadNav-OpenRoom-v0", "--feedback", str(log), "--out", str(tmp_path / "o"),
                 "--quiet"]) == 2
    err = capsys.readouterr().err
    assert f"{log}:1: made for the state" in err and not (tmp_path / "o" / "run.json").exists()
    short = write_log(tmp_path / "short.jsonl", n=1, names=(), size=4, outcomes=0)
    assert main(["--env", "OffloadNav-OpenRoom-v0", "--feedback", str(short), "--out", str(tmp_path / "o"),
                 "--quiet"]) == 2
    assert f"{short}:1 state: 4 values" in capsys.readouterr().err
    # an --init file of PPO for a DQN run: refused before anything is written
    ppo_file = tmp_path / "ppo.pt"
    save_policy(ppo_file, PPOAgent(mdp.STATE_SIZE, 2, PPOConfig()), observation_names=mdp.STATE_NAMES)
    assert main(["--env", "OffloadNav-OpenRoom-v0", "--init", str(ppo_file), "--out", str(tmp_path / "o"),
                 "--quiet"]) == 2
    assert f"policy file {ppo_file}: is a ppo policy" in capsys.readouterr().err


def test_a_ppo_run_with_corrections_resumes_and_refuses_another_init(tmp_path):
    env = ContextBanditEnv(PAYOFF)
    cfg = PPOConfig(**PPO_BANDIT, checkpoint_interval=20)
    feedback = [correction(one_hot(2), 0)]
    straight = ppo.train(env, 200, cfg, feedback=feedback)
    ppo.train(env, 200, cfg, feedback=feedback, checkpoint_dir=tmp_path, callback=lambda i: i.episode < 90)
    other = tmp_path / "other.pt"
    save_policy(other, PPOAgent(3, 2, PPOConfig(**PPO_BANDIT, seed=9)))
    with pytest.raises(CheckpointError, match="another config.*feedback"):
        ppo.train(env, 200, cfg, feedback=feedback, init_policy=other, checkpoint_dir=tmp_path)
    resumed = ppo.train(env, 200, cfg, feedback=feedback, checkpoint_dir=tmp_path)
    a, b = straight.actor.state_dict(), resumed.actor.state_dict()
    assert all(torch.equal(a[k], b[k]) for k in a)


def test_corrections_with_two_envs_stepped_together():
    import functools
    from offload_nav.core.vector_env import make_vector_env
    from support.toy_envs import tagged
    envs = make_vector_env([functools.partial(tagged, ContextBanditEnv, i, payoff=PAYOFF) for i in range(2)], False)
    try:
        feedback = [correction(one_hot(2), 0, reward=0.2, next_state=one_hot(2), done=True)]
        agent = dqn.train(envs, 400, DQNConfig(**BANDIT_DQN), feedback=feedback)
        assert [agent.act(one_hot(i)) for i in range(3)] == [0, 1, 0]
        actor = ppo.train(envs, 128, PPOConfig(**PPO_BANDIT), feedback=feedback,
                          feedback_config=FeedbackConfig(pretrain_steps=100))
        assert actor.act(one_hot(2)) == 0
    finally:
        envs.close()


# --- the anchor: a fine-tune held to its initial policy away from the corrections --------------
def test_anchor_mask_frees_only_the_states_near_a_correction():
    from offload_nav.agents.feedback import anchor_mask
    corrected = torch.tensor([[0.0, 0.0], [1.0, 1.0]])
    obs = torch.tensor([[0.05, -0.05], [0.5, 0.5], [1.0, 0.95], [0.0, 0.2]])
    assert anchor_mask(obs, corrected, 0.1).tolist() == [0.0, 1.0, 0.0, 1.0]
    assert anchor_mask(obs, None, 0.1).tolist() == [1.0] * 4


def test_the_anchor_holds_a_fine_tune_to_its_initial_policy(tmp_path):
    """A plain fine-tune (no corrections) of a file that prefers arm 1 everywhere: unanchored, RL moves
    context 0 to the reward's arm 0; anchored, the Q-values stay near the file's and so do the choices."""
    path = wrong_policy_file(tmp_path / "init.pt")
    init = load_policy(path)
    runs = {w: dqn.train(ContextBanditEnv(PAYOFF), 300, DQNConfig(**BANDIT_DQN), init_policy=path,
                         feedback_config=FeedbackConfig(anchor_weight=w)) for w in (0.0, 10.0)}
    drift = {w: max(float(np.abs(a.q_values(one_hot(i)) - init.q_values(one_hot(i))).max()) for i in range(3))
             for w, a in runs.items()}
    assert runs[0.0].act(one_hot(0)) == 0                      # RL alone follows the reward
    assert [runs[10.0].act(one_hot(i)) for i in range(3)] == [init.act(one_hot(i)) for i in range(3)]
    assert drift[10.0] < 0.5 * drift[0.0]


def test_corrected_states_are_learnt_through_the_anchor(tmp_path):
    """The same file with a correction in context 0 (the states the agent visits are the corrected
    ones): the anchor frees them, so the operator's arm wins there, and context 1 keeps the file's."""
    path = wrong_policy_file(tmp_path / "init.pt")
    feedback = [correction(one_hot(0), 0)]
    agent = dqn.train(ContextBanditEnv(PAYOFF), 300, DQNConfig(**BANDIT_DQN), init_policy=path,
                      feedback=feedback, feedback_config=FeedbackConfig(anchor_weight=10.0))
    assert agent.act(one_hot(0)) == 0 and agent.act(one_hot(1)) == 1


def test_ppos_anchor_keeps_the_actor_near_its_initial_one(tmp_path):
    env = ContextBanditEnv(PAYOFF)
    start = ppo.train(env, 640, PPOConfig(**PPO_BANDIT))
    save_policy(tmp_path / "ppo.pt", start)
    init = load_policy(tmp_path / "ppo.pt")
    feedback = [correction(one_hot(2), 0)]
    runs = {w: ppo.train(env, 640, PPOConfig(**{**PPO_BANDIT, "seed": 1}), init_policy=tmp_path / "ppo.pt",
                         feedback=feedback, feedback_config=FeedbackConfig(anchor_weight=w)) for w in (0.0, 10.0)}
    moved = {w: abs(a.probabilities(one_hot(1))[1] - init.probabilities(one_hot(1))[1]) for w, a in runs.items()}
    assert moved[0.0] > 0.05 and moved[10.0] < 0.5 * moved[0.0]   # context 1: no correction, held
    assert runs[10.0].act(one_hot(2)) == 0        # the corrected context still takes the operator's arm
