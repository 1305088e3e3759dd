"""The operator in the loop, without ROS: an override of the offloading decision and the corrections it makes.

:class:`OperatorOverride` holds the operator's last command: "robot" (the robot's own scan on board),
"cloud" (the longest range, offloaded) or "release" (back to the policy), for ``duration`` s of sim time
(0: until released). A command that cannot be meant (an unknown action, a negative, non-finite or absurd
duration, an overlong reason) raises :class:`OperatorCommandError` and changes nothing. While an override
holds, :meth:`OperatorOverride.apply` replaces the policy's choice and says so in a reason starting with
"operator:". The offload agent node (topic ``~operator``, service ``~set_operator``) and a simulated
operator in the fast env both use it.

:class:`CorrectionRecorder` turns the decisions where an override held and disagreed with the policy into
:class:`offload_nav.offload.corrections.Correction` records, and appends each one's
:class:`offload_nav.offload.corrections.Outcome` once the step is over.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional, Sequence

from offload_nav.offload.actions import Action, ActionSet, ScanRange
from offload_nav.offload.corrections import Correction, CorrectionLog, Outcome

OPERATOR_ACTIONS = ("robot", "cloud", "release")
MAX_REASON = 500
"""Characters of free text a command may carry (it goes into every decision's reason and the log)."""


class OperatorCommandError(ValueError):
    """A command refused: the message says why. Nothing was changed."""


@dataclass
class OperatorCommand:
    """``action``: robot, cloud or release; ``duration``: s of sim time (0: until released); ``reason``:
    free text, why the operator overrides."""
    action: str
    duration: float = 0.0
    reason: str = ""

    def describe(self, remaining: Optional[float] = None) -> str:
        """"cloud for 7.5 s more (reason)", "robot until released", "release"."""
        if self.action == "release":
            return "release"
        if self.duration == 0.0:
            text = f"{self.action} until released"
        elif remaining is None:
            text = f"{self.action} for {self.duration:g} s"
        else:
            text = f"{self.action} for {max(0.0, remaining):.1f} s more"
        return f"{text} ({self.reason})" if self.reason else text


def check_command(cmd: OperatorCommand, max_duration: float = 3600.0) -> OperatorCommand:
    """``cmd`` with its action normalised (stripped, lower case) and duration a float, or
    OperatorCommandError saying what is wrong."""
    action = cmd.action.strip().lower() if isinstance(cmd.action, str) else cmd.action
    if action not in OPERATOR_ACTIONS:
        raise OperatorCommandError(f"unknown action {cmd.action!r}: one of {', '.join(OPERATOR_ACTIONS)}")
    try:
        duration = float(cmd.duration)
    except (TypeError, ValueError):
        raise OperatorCommandError(f"duration {cmd.duration!r} is not a number of seconds") from None
    if not math.isfinite(duration):
        raise OperatorCommandError(f"duration {duration!r} s is not finite (0 means until released)")
    if duration < 0.0:
        raise OperatorCommandError(f"duration {duration:g} s is negative (0 means until released)")
    if duration > max_duration:
        raise OperatorCommandError(f"duration {duration:g} s is above the agent's max_override "
                                   f"({max_duration:g} s); 0 means until released")
    reason = cmd.reason if isinstance(cmd.reason, str) else str(cmd.reason)
    if len(reason) > MAX_REASON:
        raise OperatorCommandError(f"reason of {len(reason)} characters: at most {MAX_REASON}")
    return OperatorCommand(action, duration, reason.strip())


class OperatorOverride:
    """The operator's override in force, on sim time (see the module docstring).

    :attr:`ended` is set to why the last override stopped holding ("expired" / "released") when it stops,
    and cleared by :meth:`take_ended`: the node logs "back to the policy" once."""

    def __init__(self, max_duration: float = 3600.0):
        self.max_duration = float(max_duration)
        self.held: Optional[OperatorCommand] = None
        self.since = self.until = 0.0
        self.ended: Optional[str] = None
        self.accepted = self.refused = 0

    def command(self, cmd: OperatorCommand, now: float) -> str:
        """Takes ``cmd`` at sim time ``now``; returns what it did. Raises OperatorCommandError (and changes
        nothing) for a command :func:`check_command` refuses."""
        try:
            cmd = check_command(cmd, self.max_duration)
        except OperatorCommandError:
            self.refused += 1
            raise
        self.accepted += 1
        previous = self.active(now)
        if cmd.action == "release":
            self.held = None
            if previous is None:
                return "released: no override was held"
            self.ended = f"released (was: {previous.describe()})"
            return f"released {previous.describe()}: the policy decides"
        self.held, self.since = cmd, now
        self.until = now + cmd.duration if cmd.duration > 0.0 else math.inf
        self.ended = None
        return f"override: {cmd.describe()}" + (f", replacing {previous.describe()}" if previous else "")

    def active(self, now: float) -> Optional[OperatorCommand]:
        """The command holding at sim time ``now`` (None: the policy decides); one past its time expires here."""
        if self.held is None:
            return None
        if now < self.since:
            # sim time went back (a restarted clock): keep what was left of the override
            self.until, self.since = now + (self.until - self.since), now
        if now >= self.until:
            self.ended = f"expired ({self.held.describe()})"
            self.held = None
            return None
        return self.held

    def remaining(self, now: float) -> float:
        """Sim seconds the override still holds (inf: until released, 0: none)."""
        return max(0.0, self.until - now) if self.active(now) is not None else 0.0

    def take_ended(self) -> Optional[str]:
        """Why the last override stopped holding, once (None: it did not since the last call)."""
        ended, self.ended = self.ended, None
        return ended

    @staticmethod
    def target(cmd: OperatorCommand, actions: ActionSet) -> Action:
        """robot: the robot's own scan on board; cloud: the longest range (offloaded)."""
        return actions.on_board() if cmd.action == "robot" else actions.n - 1

    def apply(self, policy_choice: Action, actions: ActionSet, now: float) -> tuple[Action, Optional[str]]:
        """The action to take and the start of the decision's reason: the operator's while an override
        holds ("operator: cloud for 7.5 s more (why); the policy chose robot"; the caller appends the
        policy's own reason), else ``policy_choice`` and None."""
        cmd = self.active(now)
        if cmd is None:
            return policy_choice, None
        choice = self.target(cmd, actions)
        remaining = None if cmd.duration == 0.0 else self.until - now
        same = actions.range_of(choice) == actions.range_of(policy_choice)
        policy = "the policy agrees" if same else f"the policy chose {actions.name(policy_choice)}"
        return choice, f"operator: {cmd.describe(remaining)}; {policy}"


def action_index(action: Action, actions: ActionSet) -> Optional[int]:
    """The index of ``action`` in ``actions`` (a ScanRange of a listed range counts as its index); None
    for a range of its own, which no policy output can learn."""
    if isinstance(action, ScanRange):
        return actions.index_of(actions.range_of(action))
    return int(actions.check(action))


class CorrectionRecorder:
    """Records the decisions an override held on and disagreed with the policy (``log`` None: none are
    written, the decisions are still counted), and then their outcomes.

    Per decision: first :meth:`outcome` of the step that just ended (when one is pending), then
    :meth:`decision`. At an episode's end :meth:`outcome` with ``done`` True."""

    def __init__(self, log: Optional[CorrectionLog], world: str, source: str = "ros",
                 state_names: Sequence[str] = ()):
        self.log, self.world, self.source = log, world, source
        self.state_names = list(state_names)
        self.pending: Optional[str] = None
        self.corrections = self.outcomes = 0

    def decision(self, state, policy_name: str, policy_choice: int, policy_scores, operator_choice: Optional[int],
                 action_names: Sequence[str], time: float, reason: str, episode: str = "") -> Optional[str]:
        """The correction's id when this decision is one (an override held, ``operator_choice`` not None,
        and differs from ``policy_choice``; both action indices), else None."""
        if operator_choice is None or policy_choice is None or int(operator_choice) == int(policy_choice):
            return None
        c = Correction(state=[float(v) for v in state], policy_action=int(policy_choice),
                       operator_action=int(operator_choice), state_names=list(self.state_names),
                       policy_scores=[float(v) for v in policy_scores or ()], policy=policy_name,
                       action_names=list(action_names), time=float(time), world=self.world, episode=episode,
                       source=self.source, reason=reason)
        if self.log is not None:
            self.log.append(c)
        self.corrections += 1
        self.pending = c.id
        return c.id

    def outcome(self, reward: Optional[float], collisions: int, next_state=None, done: bool = False) -> Optional[str]:
        """Appends the pending correction's outcome; returns its id (None: no correction was pending)."""
        cid, self.pending = self.pending, None
        if cid is None:
            return None
        o = Outcome(id=cid, reward=None if reward is None else float(reward), collisions=int(collisions),
                    next_state=None if next_state is None else [float(v) for v in next_state], done=bool(done))
        if self.log is not None:
            self.log.append(o)
        self.outcomes += 1
        return cid
