"""Small worlds and noise-free simulators for the unit tests."""
from offload_nav.jackal_sim import JackalSim, SimConfig
from offload_nav.world import Box, Cylinder, World

EXACT = dict(range_noise_std=0.0, dropout_prob=0.0, odom_noise_linear=0.0, odom_noise_angular=0.0,
             odom_yaw_drift=0.0)


def wall_world(wall_x: float = 3.0, thickness: float = 0.1) -> World:
    """A 10 m wall across the x axis at wall_x (its near face at wall_x - thickness/2), a post at (0, 3)."""
    return World(name="wall", bounds=(-5.0, -5.0, 5.0, 5.0),
                 obstacles=(Box((wall_x, 0.0, 0.5), (thickness, 10.0, 1.0)), Cylinder((0.0, 3.0, 0.5), 0.3, 1.0)),
                 start=(0.0, 0.0, 0.0), goal=(2.0, 0.0))


def exact_sim(world: World | None = None, **overrides) -> JackalSim:
    return JackalSim(world or wall_world(), SimConfig(**{**EXACT, **overrides}))


def drive(sim: JackalSim, v: float, w: float, seconds: float) -> None:
    end = sim.time + seconds - 1e-9
    while sim.time < end:
        sim.command(v, w)
        sim.step()
