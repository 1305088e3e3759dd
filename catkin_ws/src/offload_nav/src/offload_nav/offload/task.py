"""An episode's task: start, goal, access point and temperature, drawn per the env's options."""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from offload_nav.sim.jackal_sim import JackalSim
from offload_nav.world.model import NetworkSpec, TemperatureSpec, TemperatureZone


@dataclass(frozen=True)
class Task:
    start: tuple            # (x, y, yaw), world frame
    goal: tuple             # (x, y), world frame
    network: NetworkSpec
    temperature: TemperatureSpec


def free_pose(sim: JackalSim, rng: np.random.Generator, margin: float = 0.6) -> tuple[float, float, float]:
    """A random pose where the robot touches nothing and stays ``margin - 0.3`` m from the world."""
    xmin, ymin, xmax, ymax = sim.world.bounds
    for _ in range(500):
        x, y = rng.uniform(xmin + margin, xmax - margin), rng.uniform(ymin + margin, ymax - margin)
        yaw = rng.uniform(-math.pi, math.pi)
        if sim.bullet.robot_contact(x, y, yaw) is None and not sim.bullet.near_world(x, y, yaw, margin - 0.3):
            return (float(x), float(y), float(yaw))
    raise RuntimeError(f"{sim.world.source}: found no free pose in 500 draws")


def sample_task(sim: JackalSim, config, rng: np.random.Generator) -> Task:
    """The world's own task, with what ``config`` (an EnvConfig) randomises: start and goal
    (random_start_goal, at least min_start_goal_distance apart), the access point, the temperature
    field, and the network range override."""
    c, w = config, sim.world
    start, goal = w.start, w.goal
    if c.random_start_goal:
        for _ in range(200):
            start = free_pose(sim, rng)
            g = free_pose(sim, rng)
            if math.hypot(g[0] - start[0], g[1] - start[1]) >= c.min_start_goal_distance:
                goal = (g[0], g[1])
                break
    net = w.network
    if c.randomize_access_point:
        ap = free_pose(sim, rng)
        net = replace(net, access_point=(ap[0], ap[1]))
    if c.network_range > 0:
        net = replace(net, range=c.network_range)
    temp = w.temperature
    if c.randomize_temperature:
        hot = free_pose(sim, rng)
        temp = TemperatureSpec(ambient=float(rng.uniform(15.0, 35.0)), optimal=temp.optimal,
                               zones=(TemperatureZone((hot[0], hot[1]), float(rng.uniform(1.0, 3.0)),
                                                      float(rng.uniform(40.0, 60.0))),))
    return Task(start, goal, net, temp)
