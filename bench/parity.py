#!/usr/bin/env python3
"""Parity of the fast env and the ROS graph: the same policies, world and seeds through both.

Runs the heuristic and the shipped Double DQN in OffloadNavEnv (in-process) and through the running
graph (offload_nav.launch agent:=false, NavigationEnvROS, real_time_factor 2 by default), then prints
``parity_<policy>_<metric>_ratio`` (ROS mean / fast env mean), ``parity_<policy>_success_equal`` and
the per-episode figures; written to bench/results/parity.txt.
Usage: python bench/parity.py [--world dead_end.yaml] [--seeds 2] [--real-time-factor 2]
"""
import argparse
import time

from _common import PKG, report
from _launch import measure_under_launch

from offload_nav.offload.parity import METRICS, TOLERANCE, compare, failures

POLICIES = {"heuristic": "heuristic", "ddqn": str(PKG / "models" / "offload_ddqn.pt")}
FIELDS = ("success", "time_to_goal", "path_length", "cloud_queries", "bytes_offloaded", "scan_computation",
          "collisions", "sim_time")


def launch_text(world: str, rtf: float) -> str:
    return f"""<launch>
  <include file="$(find offload_nav)/launch/offload_nav.launch">
    <arg name="world" value="{world}"/>
    <arg name="agent" value="false"/>
    <arg name="real_time_factor" value="{rtf}"/>
  </include>
</launch>
"""


def ros_episodes(master: str, world: str, seeds: int, queue) -> None:
    """The listener: every (policy, seed) episode through the graph; puts {policy: [summary, ...]}."""
    import os
    os.environ["ROS_MASTER_URI"] = master
    import rospy
    from offload_nav.core.paths import resolve
    from offload_nav.ros.ros_env import NavigationEnvROS
    from offload_nav.world import load_world
    rospy.init_node("parity_bench", anonymous=True)
    env = NavigationEnvROS(load_world(resolve(world, "worlds")), max_episode_time=150.0, service_timeout=60.0)
    env.warm_up()
    queue.put(play(env, "ros", seeds))


def play(env, side: str, seeds: int) -> dict:
    """{policy label: [episode summary per seed]} of every policy on ``env``."""
    from offload_nav.core.episode import run_episode
    from offload_nav.offload.baselines import make_policy
    out = {}
    for label, name in POLICIES.items():
        for seed in range(seeds):
            ep = run_episode(env, make_policy(name), seed).summary
            print(f"  {side:4s} {label} seed {seed}: " + ", ".join(f"{k} {ep.get(k)}" for k in FIELDS), flush=True)
            out.setdefault(label, []).append(ep)
    return out


def env_episodes(world: str, seeds: int) -> dict:
    from offload_nav.offload.env import EnvConfig, OffloadNavEnv
    env = OffloadNavEnv(EnvConfig(worlds=[world]))
    out = play(env, "env", seeds)
    env.close()
    return out


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--world", default="dead_end.yaml")
    p.add_argument("--seeds", type=int, default=2)
    p.add_argument("--real-time-factor", type=float, default=2.0)
    args = p.parse_args()
    t0 = time.time()
    # the graph first, its listener forked (not spawned: a spawned child gets this process' sys.path,
    # where catkin's devel __init__ put the source tree first, without offload_nav.msg) before this
    # process loads torch and pybullet for the fast env
    ros, _ = measure_under_launch(launch_text(args.world, args.real_time_factor), "_parity_", ros_episodes,
                                  (args.world, args.seeds), timeout=args.seeds * len(POLICIES) * 200 + 120,
                                  start_method="fork")
    fast = env_episodes(args.world, args.seeds)
    figures, notes = {}, [f"world {args.world}, seeds 0..{args.seeds - 1}, real_time_factor "
                          f"{args.real_time_factor}; ratio = ROS mean / fast env mean; tolerance 1 +- {TOLERANCE}"]
    for label in POLICIES:
        ratios = compare(fast[label], ros[label])
        figures[f"parity_{label}_success_equal"] = ratios["success_equal"]
        for m in METRICS:
            figures[f"parity_{label}_{m}_ratio"] = round(ratios[m], 3)
        for side, eps in (("env", fast[label]), ("ros", ros[label])):
            for i, ep in enumerate(eps):
                notes.append(f"{side} {label} seed {i}: " + ", ".join(f"{k} {ep.get(k)}" for k in FIELDS))
        bad = failures(ratios)
        notes.append(f"{label}: " + ("parity" if not bad else "; ".join(bad)))
    figures["parity_wall_s"] = round(time.time() - t0, 1)
    report("parity", figures, notes)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
