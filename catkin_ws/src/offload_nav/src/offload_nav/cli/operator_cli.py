"""``rosrun offload_nav operator``: override the offload agent's decision from the command line.

::

    operator cloud --for 10 [--reason TEXT]     # offload for 10 s of sim time
    operator robot --until-released
    operator release                            # back to the policy
    ... [--ns /robot1 | --agent /robot1/offload_agent] [--timeout 5]

Calls the agent's ``~set_operator`` service (offload_nav/SetOperator) and prints its answer. Exit code:
0 accepted, 2 refused (the agent says why; argparse's usage errors exit 2 as well), 1 the agent
unreachable (not running, or no answer within ``--timeout`` wall seconds). The agent checks the
command (:func:`offload_nav.offload.operator.check_command`), so its limits (``~max_override``) hold
whoever sends it. It uses rospy but starts no node: a service call needs none.
"""
from __future__ import annotations

import argparse
import sys
from typing import Optional, Sequence

import rospy

from offload_nav.offload.operator import OPERATOR_ACTIONS

ACCEPTED, UNREACHABLE, REFUSED = 0, 1, 2


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="operator", description="Override the offload agent's decision: force "
                                "robot or cloud for a time, or release the override (back to the policy).")
    p.add_argument("action", choices=OPERATOR_ACTIONS, help="robot: the robot's own scan on board; cloud: the "
                   "longest range, offloaded; release: the policy decides again")
    how_long = p.add_mutually_exclusive_group()
    how_long.add_argument("--for", dest="duration", type=float, metavar="S",
                          help="seconds of sim time the override holds (robot and cloud need this or --until-released)")
    how_long.add_argument("--until-released", action="store_true", help="hold until `operator release`")
    p.add_argument("--reason", default="command line", help="free text, shown in the decisions and the corrections log")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--ns", help="namespace of the robot's graph (its agent is NS/offload_agent)")
    where.add_argument("--agent", help="the agent's node name (default offload_agent, in ROS_NAMESPACE)")
    p.add_argument("--timeout", type=float, default=5.0, help="wall seconds to wait for the agent (default 5)")
    return p


def service_name(ns: Optional[str], agent: Optional[str]) -> str:
    if agent:
        return f"{agent.rstrip('/')}/set_operator"
    if ns:
        return f"{'/' + ns.strip('/') if ns.strip('/') else ''}/offload_agent/set_operator"
    return "offload_agent/set_operator"


def main(argv: Optional[Sequence[str]] = None) -> int:
    p = parser()
    args = p.parse_args(rospy.myargv(sys.argv)[1:] if argv is None else argv)
    if args.action == "release":
        if args.duration is not None or args.until_released:
            p.error("release takes neither --for nor --until-released")
        duration = 0.0
    elif args.until_released:
        duration = 0.0
    elif args.duration is None:
        p.error(f"{args.action}: say how long, --for S (sim seconds) or --until-released")
    else:
        duration = args.duration     # the agent judges it (a negative or absurd one is refused there)
    from offload_nav.srv import SetOperator
    name = rospy.resolve_name(service_name(args.ns, args.agent))
    try:
        rospy.wait_for_service(name, timeout=args.timeout)
        res = rospy.ServiceProxy(name, SetOperator)(args.action, duration, args.reason)
    except rospy.ROSException as exc:
        print(f"operator: no offload agent answers on {name} within {args.timeout:g} s (is it running? "
              f"--ns / --agent name another one): {exc}", file=sys.stderr)
        return UNREACHABLE
    except rospy.ServiceException as exc:
        print(f"operator: {name} failed: {exc}", file=sys.stderr)
        return UNREACHABLE
    if res.accepted:
        print(f"accepted: {res.message}")
        return ACCEPTED
    print(f"refused: {res.message}", file=sys.stderr)
    return REFUSED
