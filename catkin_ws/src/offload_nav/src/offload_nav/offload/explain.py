"""Explanations a person can read: why the offloading policy chose its action.

For a learned policy (a ReLU MLP: :class:`offload_nav.agents.policy_io.TorchPolicy`, or the
:class:`offload_nav.offload.baselines.LearnedPolicy` wrapping one) the explanation is

* the **margin**: the chosen action's score minus the best other action's score;
* the **attribution** of each state feature: gradient x input of the chosen action's score. A ReLU
  MLP is piecewise linear, so the gradient at ``x`` is exact and cheap in numpy: the output row of
  the chosen action back through the active ReLU units, ``W_out[a] . diag(m_k) . W_k ... diag(m_1) . W_1``
  (``m_k`` the 0/1 masks of the units active at ``x``). For a network without biases the attributions
  sum exactly to the score (``f(x) = grad f(x) . x``); with biases the rest of the score is the
  biases' share along the active path;
* the **features** that pushed the decision most, each with a short phrase of its physical meaning
  ("goal 9.8 m ahead", "link strong (edge 0.7)"), denormalised with :class:`StateConfig`.

The scores are the network's raw outputs: Q-values (DQN, Double DQN) or **logits** (PPO). For PPO the
logits are used for the attribution and the margin, not the probabilities: the action chosen is the
same (softmax keeps the order), a logit margin is the log of the probabilities' ratio, and the logits
are piecewise linear in the state, so gradient x input stays exact and complete; a probability's
gradient saturates near 0 and 1 and would explain confident decisions by almost nothing.

Which features are shown (``top``, 3 by default): the largest positive attributions, which pushed the
chosen action's score up; when fewer than ``top`` are positive the rest are filled with the largest
``|attribution|`` among the others, and those appear after "despite" in the text (they pushed
against the decision). For example::

    cloud: goal 9.8 m ahead, map ahead unknown (known 0.12), link strong (edge 0.7) (ddqn, margin 0.21)

Rule-based policies (the baselines) have no scores: their explanation is their rule
(``policy.explain``), margin NaN; the heuristic lists the two features its rule reads (cloud_staleness,
s6_network_edge) with attribution NaN (a rule has no gradient). :func:`explain_decision` never raises
for a policy without a network; it falls back to ``policy.explain``. No ROS, no torch.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Optional, Sequence

import numpy as np

from offload_nav.offload.mdp import STATE_NAMES, StateConfig

# --- wording thresholds (normalised feature values; the words are for people, not the policy) -------
# s6 (distance to the network edge / range): the heuristic never offloads below 0.15 (its
# min_edge_fraction), so below it is "near the edge"; from 0.4 on the capacity (eq. 2.4) is well up
LINK_STRONG_EDGE = 0.4      # s6 >= this: "link strong"
LINK_NEAR_EDGE = 0.15       # 0 < s6 < this: "near the network edge"; in between: "link weak"; <= 0: out of range
# known_fraction_near: below a third the map around is mostly unexplored, above two thirds mostly mapped
MAP_UNKNOWN_BELOW = 1.0 / 3.0   # "map ahead unknown"
MAP_KNOWN_FROM = 2.0 / 3.0      # "map ahead known"; in between "partly known"
# s5 (goal bearing / pi): within 30 degrees of the heading the goal is "ahead", beyond 150 "behind"
AHEAD_DEG, BEHIND_DEG = 30.0, 150.0
STOPPED_SPEED = 0.05        # m/s: slower than this is "stopped"
AT_OPTIMUM_DEG = 0.5        # deg C from T_opt: "at the optimal temperature"
# the scan ranges a no-return s1 can stand for (the thesis' two: robot 1.2 m, cloud 12 m)
DEFAULT_SCAN_RANGES = (1.2, 12.0)


@dataclass
class FeatureAttribution:
    """One state feature in an explanation: its name (``STATE_NAMES``), normalised value, attribution
    (gradient x input of the chosen action's score; NaN for a rule) and a short human phrase."""
    name: str
    value: float
    attribution: float
    text: str


@dataclass
class Explanation:
    """Why a policy chose ``action_name``: the scores per action (Q-values or logits; empty for a rule),
    the margin (chosen minus best other; NaN without scores), the features that pushed most, and
    the whole as one line of ``text``."""
    action_name: str
    scores: list[float] = field(default_factory=list)
    margin: float = math.nan
    features: list[FeatureAttribution] = field(default_factory=list)
    text: str = ""


# --- the network and its gradient ---------------------------------------------------------------

def network_layers(policy_or_layers: Any) -> Optional[list]:
    """The ``[(W, b), ...]`` (float64) of a ReLU MLP policy: a TorchPolicy (``_layers``), a wrapper with
    one in ``.model`` (LearnedPolicy), a DQN / PPO agent (``q_net`` / ``actor``), an ``nn.Sequential``
    of Linear and ReLU, or the list itself. None when it has no network (a rule-based policy)."""
    p = policy_or_layers
    if isinstance(p, (list, tuple)) and p and all(isinstance(l, (list, tuple)) and len(l) == 2 for l in p):
        return [(np.asarray(w, np.float64), np.asarray(b, np.float64)) for w, b in p]
    for obj in (p, getattr(p, "model", None)):
        layers = getattr(obj, "_layers", None)
        if layers is not None:
            return layers
    net = getattr(getattr(p, "q_net", None) or getattr(p, "actor", None), "net", None) or p
    if type(net).__name__ == "Sequential":     # torch only imported by whoever built it
        linears = [m for m in net if type(m).__name__ == "Linear"]
        if linears:
            return [(m.weight.detach().double().cpu().numpy(), m.bias.detach().double().cpu().numpy()
                     if m.bias is not None else np.zeros(m.weight.shape[0])) for m in linears]
    return None


def _require_layers(policy_or_layers) -> list:
    layers = network_layers(policy_or_layers)
    if layers is None:
        raise TypeError(f"{type(policy_or_layers).__name__} has no ReLU network to attribute")
    return layers


def _forward_and_gradient(layers: list, x: np.ndarray, action: int) -> tuple[np.ndarray, np.ndarray]:
    """The network's outputs at ``x`` and the gradient of output ``action`` with respect to ``x``."""
    *hidden, (w_out, b_out) = layers
    masks = []
    h = x
    for w, b in hidden:
        z = w @ h + b
        masks.append(z > 0.0)         # ReLU'(0) = 0, as torch's autograd takes it
        h = np.where(masks[-1], z, 0.0)
    out = w_out @ h + b_out
    g = w_out[action].copy()
    for (w, _), m in zip(reversed(hidden), reversed(masks)):
        g = (g * m) @ w               # an inactive unit passes no gradient
    return out, g


def _as_state(state, size: int) -> np.ndarray:
    x = np.asarray(state, dtype=np.float64).reshape(-1)
    if x.shape[0] != size:
        raise ValueError(f"state has {x.shape[0]} values, the network expects {size}")
    if not np.isfinite(x).all():
        raise ValueError(f"state is not finite: {x.tolist()}")
    return x


def attribution(policy_or_layers, state, action: int, baseline=None) -> np.ndarray:
    """Gradient x input of output ``action`` (a Q-value or a logit) at ``state``, one value per feature.

    ``baseline`` (default zeros): multiplies the gradient by ``state - baseline`` instead (the
    gradient is still taken at ``state``). With zeros and a bias-free network the values sum to the
    score."""
    layers = _require_layers(policy_or_layers)
    x = _as_state(state, layers[0][0].shape[1])
    n_out = layers[-1][0].shape[0]
    if not (0 <= int(action) < n_out):
        raise ValueError(f"action {action!r}: the network has {n_out} outputs")
    _, g = _forward_and_gradient(layers, x, int(action))
    ref = np.zeros_like(x) if baseline is None else _as_state(baseline, x.shape[0])
    return g * (x - ref)


# --- the phrases ----------------------------------------------------------------------------------

def _num(v: float, digits: int = 2) -> str:
    """0.70 -> "0.7", 0.08 -> "0.08", 12.0 -> "12"."""
    s = f"{v:.{digits}f}"
    return s.rstrip("0").rstrip(".") if "." in s else s


def _bearing(s5: float) -> str:
    deg = s5 * 180.0                  # positive: to the left (ROS: counter-clockwise)
    if abs(deg) <= AHEAD_DEG:
        return "ahead"
    if abs(deg) >= BEHIND_DEG:
        return "behind"
    return "to the left" if deg > 0 else "to the right"


def feature_text(name: str, value: float, config: StateConfig = StateConfig(),
                 state: Optional[Sequence[float]] = None,
                 scan_ranges: Sequence[float] = DEFAULT_SCAN_RANGES) -> str:
    """A short phrase of one state feature's physical meaning. ``state``: the whole state, so the goal
    distance can say where the goal is (s5); ``scan_ranges``: the ranges a no-return s1 stands for."""
    v = float(value)
    c = config
    if name == "s1_front_range":
        d = v * c.max_laser_range
        # no return counts as the processed scan's range (mdp): at a scan's range nothing was seen
        if any(abs(d - r) < 0.005 for r in scan_ranges) or v >= 1.0:
            return f"nothing within {_num(d, 1)} m ahead"
        return f"obstacle {_num(d, 1)} m ahead"
    if name == "s2_speed":
        s = v * c.max_speed
        if abs(s) < STOPPED_SPEED:
            return "stopped"
        return f"{'moving' if s > 0 else 'backing off'} at {abs(s):.1f} m/s"
    if name == "s3_temperature":
        dt = v * c.temperature_scale
        if abs(dt) < AT_OPTIMUM_DEG:
            return "at the optimal temperature"
        return f"{abs(dt):.1f} deg C {'above' if dt > 0 else 'below'} the optimal temperature"
    if name == "s4_goal_distance":
        where = _bearing(float(state[STATE_NAMES.index("s5_goal_angle")])) \
            if state is not None and len(state) == len(STATE_NAMES) else "away"
        if v >= 1.0:                  # clipped: at least the scale
            return f"goal {_num(c.goal_distance_scale, 1)} m or more {where}"
        return f"goal {v * c.goal_distance_scale:.1f} m {where}"
    if name == "s5_goal_angle":
        where = _bearing(v)
        deg = abs(v * 180.0)
        return "goal ahead" if where == "ahead" else f"goal {where} ({deg:.0f} deg)"
    if name == "s6_network_edge":
        if v <= 0.0:
            return "out of network range"
        if v < LINK_NEAR_EDGE:
            return f"near the network edge (edge {_num(v)})"
        return f"link {'strong' if v >= LINK_STRONG_EDGE else 'weak'} (edge {_num(v)})"
    if name == "known_fraction_near":
        word = "unknown" if v < MAP_UNKNOWN_BELOW else "known" if v >= MAP_KNOWN_FROM else "partly known"
        return f"map ahead {word} (known {_num(v)})"
    if name == "information_gain":
        m2 = v * c.gain_scale
        return "no new map this step" if m2 < 0.05 else f"map gained {m2:.1f} m^2 this step"
    if name == "cloud_staleness":
        # 1 is "no cloud result yet" (mdp); an older map than the scale is clipped to 1 too
        if v >= 1.0:
            return "no cloud map yet"
        return f"cloud map {v * c.staleness_scale:.0f} s old"
    return f"{name} {_num(v)}"


# --- the decision ---------------------------------------------------------------------------------

def _names_for(policy, n: int, action_names: Optional[Sequence[str]]) -> list:
    if action_names is not None:
        names = [str(a) for a in action_names]
        if len(names) != n:
            raise ValueError(f"{len(names)} action names for {n} actions")
        return names
    try:
        from offload_nav.offload.actions import ActionSet
        names = ActionSet(getattr(policy, "ranges", None) or ()).names()
    except Exception:   # ranges that ActionSet refuses: still name the actions
        names = []
    return names if len(names) == n else [f"action {i}" for i in range(n)]


def _pick(attr: np.ndarray, top: int) -> list:
    """Indices of the ``top`` features shown: positive attributions largest first, then largest |.|."""
    order = sorted(range(len(attr)), key=lambda i: -attr[i])
    chosen = [i for i in order if attr[i] > 0.0][:top]
    rest = sorted((i for i in range(len(attr)) if i not in chosen), key=lambda i: -abs(attr[i]))
    return chosen + rest[:max(0, top - len(chosen))]


def _rule_features(policy, x: Optional[np.ndarray], config: StateConfig) -> list:
    """The features a rule says it reads (``policy.rule_features``; the heuristic: staleness and s6),
    attribution NaN. (Read off the policy, not by type: the baselines import this module.)"""
    names = tuple(getattr(policy, "rule_features", ()))
    if not names or x is None or len(x) != len(STATE_NAMES):
        return []
    return [FeatureAttribution(n, float(x[STATE_NAMES.index(n)]), math.nan,
                               feature_text(n, float(x[STATE_NAMES.index(n)]), config, x))
            for n in names]


def _explain_rule(policy, state, info, action_names, config) -> Explanation:
    try:
        scores, reason = policy.explain(state, info)
    except Exception as exc:    # an oracle without its info: say so rather than take the caller down
        scores, reason = [], f"{getattr(policy, 'name', type(policy).__name__)}: no explanation ({exc})"
    try:
        x = np.asarray(state, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        x = None
    name = ""
    try:
        a = policy.act(state, info)
        from offload_nav.offload.actions import ActionSet
        acts = ActionSet(getattr(policy, "ranges", None) or ())
        name = action_names[a] if action_names is not None and isinstance(a, int) else acts.name(a)
    except Exception:   # an oracle without info, an odd action: the rule's reason still says it
        pass
    scores = [float(s) for s in scores]
    reason = str(reason)
    text = f"{name}: {reason}" if name and not reason.startswith(f"{name}:") else reason
    return Explanation(name, scores, math.nan, _rule_features(policy, x, config), text)


def explain_decision(policy, state, info: Optional[dict] = None, action_names: Optional[Sequence[str]] = None,
                     top: int = 3, config: Optional[StateConfig] = None,
                     scan_ranges: Optional[Sequence[float]] = None) -> Explanation:
    """Why ``policy`` chooses its action in ``state`` (see the module docstring).

    A learned policy: the argmax of its scores (Q-values or PPO logits), the margin, the ``top``
    features that pushed it most and a line such as "cloud: goal 9.8 m ahead, ... (ddqn, margin 0.21)".
    A rule-based policy: its rule (``policy.explain``), no scores, margin NaN. ``action_names``:
    default the policy's ranges' names ("robot", "cloud"); ``config``: the state's normalisations
    (default the policy's ``state_config``, else StateConfig()); ``scan_ranges``: the ranges a
    no-return s1 stands for (default the thesis' two and the policy's ranges)."""
    if config is None:
        config = getattr(policy, "state_config", None) or StateConfig()
    if scan_ranges is None:
        scan_ranges = tuple(DEFAULT_SCAN_RANGES) + tuple(getattr(policy, "ranges", None) or ())
    layers = network_layers(policy)
    if layers is None:
        return _explain_rule(policy, state, info, action_names, config)
    x = _as_state(state, layers[0][0].shape[1])
    out, _ = _forward_and_gradient(layers, x, 0)
    scores = [float(s) for s in out]
    a = int(np.argmax(out))
    _, g = _forward_and_gradient(layers, x, a)
    attr = g * x
    others = [s for i, s in enumerate(scores) if i != a]
    margin = scores[a] - max(others) if others else math.nan
    names = _names_for(policy, len(scores), action_names)
    model = getattr(policy, "model", policy)
    obs_names = list(getattr(model, "observation_names", None) or ())
    if len(obs_names) != len(x):
        obs_names = list(STATE_NAMES) if len(x) == len(STATE_NAMES) else [f"x{i}" for i in range(len(x))]
    features = [FeatureAttribution(obs_names[i], float(x[i]), float(attr[i]),
                                   feature_text(obs_names[i], float(x[i]), config, x, scan_ranges))
                for i in _pick(attr, int(top))]
    if {"s4_goal_distance", "s5_goal_angle"} <= {f.name for f in features}:
        # the bearing has a phrase of its own: the distance's says no direction ("goal 9.8 m away")
        for f in features:
            if f.name == "s4_goal_distance":
                f.text = feature_text(f.name, f.value, config, None, scan_ranges)
    phrases = [f.text if f.attribution > 0.0 else f"despite {f.text}" for f in features]
    algo = getattr(model, "algorithm", None) or getattr(policy, "algorithm", None)
    tail = f"{algo}, margin {margin:.2f}" if algo else f"margin {margin:.2f}"
    text = f"{names[a]}: {', '.join(phrases)} ({tail})" if phrases else f"{names[a]} ({tail})"
    return Explanation(names[a], scores, float(margin), features, text)
