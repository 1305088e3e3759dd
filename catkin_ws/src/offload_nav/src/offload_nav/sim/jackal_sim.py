"""The Jackal simulator core: world, base, odometry, lidar and collisions, with no ROS.

The ``jackal_sim`` node and the training env both drive this class, step by step, so what policies
are trained on is what runs. The base is kinematic: pybullet places it and answers ray and contact
queries; a motion that would put the chassis into an obstacle is not taken (the robot stops at the
obstacle, as a bumper-stopped robot does) and counts as one collision until contact ends.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

import numpy as np

from offload_nav.core.geometry import wrap_angle
from offload_nav.core.params import param, validate
from offload_nav.core.paths import resolve
from offload_nav.sim.bullet_world import BulletWorld
from offload_nav.sim.kinematics import BaseLimits, SkidSteerBase, integrate_pose
from offload_nav.sim.lidar import CASTERS, BulletCaster, PlanarLidar, SliceCaster
from offload_nav.sim.odometry import DriftingOdometry
from offload_nav.sim.urdf import joint_to
from offload_nav.world.model import World

CONTACT_RELEASE_M = 0.05
"""A collision ends once the chassis is this far from every obstacle."""


@dataclass
class SimConfig:
    """Parameters of the simulator (the ``jackal_sim`` node's ``~params``); see config/jackal_sim.yaml."""
    world: str = param("dead_end.yaml", "World file (.yaml or .sdf); relative names are looked up in worlds/")
    urdf: str = param("urdf/jackal.urdf", "Robot description; relative paths are from the package directory")
    update_rate: float = param(50.0, "Simulation and odometry rate, Hz (the physics step is 1/update_rate)",
                               lo=5.0, hi=1000.0)
    real_time_factor: float = param(1.0, "Node only: 1 real time, >1 faster, 0 as fast as the CPU allows",
                                    lo=0.0, hi=1000.0)
    max_vel_x: float = param(2.0, "Linear speed limit, m/s (Jackal: 2.0)", lo=0.0, lo_open=True, hi=10.0)
    max_vel_theta: float = param(4.0, "Angular speed limit, rad/s (Jackal: 4.0)", lo=0.0, lo_open=True, hi=20.0)
    acc_lim_x: float = param(10.0, "Linear acceleration limit, m/s^2", lo=0.0, lo_open=True, hi=100.0)
    acc_lim_theta: float = param(20.0, "Angular acceleration limit, rad/s^2", lo=0.0, lo_open=True, hi=200.0)
    cmd_vel_timeout: float = param(0.5, "A command older than this (sim s) is dropped and the robot stops",
                                   lo=0.0, lo_open=True, hi=60.0)
    scan_rate: float = param(10.0, "Lidar revolutions per second, Hz (RPLidar A2: 10)", lo=0.1, hi=100.0)
    beams: int = param(720, "Beams per 360-degree revolution", lo=8, hi=100000)
    range_min: float = param(0.15, "Closest measurable range, m (closer reads -inf, REP 117)", lo=0.0, hi=5.0)
    range_max: float = param(12.0, "Farthest measurable range, m (beyond reads +inf, REP 117)",
                             lo=0.0, lo_open=True, hi=100.0)
    range_noise_std: float = param(0.01, "Std of Gaussian range noise on each hit, m", lo=0.0, hi=1.0)
    dropout_prob: float = param(0.0, "Probability that a beam returns nothing (+inf)", lo=0.0, hi=1.0)
    lidar_caster: str = param("planar", "How beams are cast: 'planar' against the world mesh's cross-section at "
                                        "the lidar's height (C++, fast), or 'bullet' with pybullet's 3D "
                                        "rayTestBatch (the two agree within 1 cm)", choices=CASTERS)
    odom_noise_linear: float = param(0.01, "Odometry: relative std of each step's travelled distance",
                                     lo=0.0, hi=1.0)
    odom_noise_angular: float = param(0.02, "Odometry: relative std of each step's rotation", lo=0.0, hi=1.0)
    odom_yaw_drift: float = param(0.002, "Odometry: yaw random walk, rad per sqrt(m) travelled", lo=0.0, hi=1.0)
    seed: int = param(0, "Seed of the noise generators; -1 draws a fresh one", lo=-1)
    start: list = param([], "Node only: start pose [x, y, yaw] replacing the world's; [] keeps the world's")
    frame_prefix: str = param("", "Node only: prefix of the robot's frame ids (e.g. 'robot1/'), for several robots")
    publish_world_tf: bool = param(True, "Node only: publish world->map (static, at the start pose) so rviz "
                                         "can show the world's obstacles; a real robot has no world frame")
    publish_clock: bool = param(True, "Node only: publish /clock (this simulator owns sim time); false: follow "
                                      "/clock from another jackal_sim (a second robot), stepping to its time")

    def __post_init__(self):
        validate(self, "SimConfig")


@dataclass
class StepResult:
    """What one simulation step produced."""
    time: float
    scan: Optional[np.ndarray]                 # ranges when a revolution completed this step
    scan_time: float                           # sim time the scan was taken (valid with scan)
    new_collision: bool                        # a contact began this step
    contact_point: Optional[tuple[float, float, float]]
    command_timed_out: bool


class JackalSim:
    """One simulated Jackal in one world. Time only moves forward, also across resets."""

    def __init__(self, world: World, config: SimConfig | None = None):
        self.world = world
        self.config = config or SimConfig()
        c = self.config
        self.dt = 1.0 / c.update_rate
        urdf = resolve(c.urdf)
        self.bullet = BulletWorld(world, urdf)
        mount = joint_to(urdf, "laser")
        self.laser_offset = (mount.xyz[0], mount.xyz[1], mount.xyz[2], mount.rpy[2])
        self.rng = np.random.default_rng(None if c.seed < 0 else c.seed)
        self.base = SkidSteerBase(BaseLimits(c.max_vel_x, c.max_vel_theta, c.acc_lim_x, c.acc_lim_theta))
        self.odometry = DriftingOdometry(c.odom_noise_linear, c.odom_noise_angular, c.odom_yaw_drift, self.rng)
        self._planar = c.lidar_caster == "planar"
        caster = (SliceCaster(*self.bullet.mesh, z=self.laser_offset[2]) if self._planar
                  else BulletCaster(self.bullet.client))
        self.lidar = PlanarLidar(caster, c.beams, c.range_min, c.range_max,
                                 c.range_noise_std, c.dropout_prob, self.rng)
        self.time = 0.0
        self._steps_per_scan = max(1, int(round(c.update_rate / c.scan_rate)))
        self.reset()

    @property
    def effective_scan_rate(self) -> float:
        """The rate scans really come at, Hz: one every round(update_rate / scan_rate) steps (equal to
        ``scan_rate`` when update_rate is a multiple of it)."""
        return 1.0 / (self.dt * self._steps_per_scan)

    # --- episode ---------------------------------------------------------------------------
    def reset(self, pose: tuple[float, float, float] | None = None, seed: int | None = None) -> None:
        """Puts the robot at ``pose`` (default: the world's start), stopped, with odometry restarted
        at zero and the collision count cleared. Raises ValueError for a pose in collision."""
        x, y, yaw = pose if pose is not None else self.world.start
        if not all(math.isfinite(v) for v in (x, y, yaw)):
            raise ValueError(f"reset pose {pose} is not finite")
        if self.bullet.robot_contact(x, y, yaw) is not None:
            raise ValueError(f"reset pose ({x:.2f}, {y:.2f}, {yaw:.2f}) puts the robot inside an obstacle")
        if seed is not None:
            self.rng.bit_generator.state = np.random.default_rng(seed).bit_generator.state
        self.x, self.y, self.yaw = float(x), float(y), wrap_angle(float(yaw))
        self.bullet.place_robot(self.x, self.y, self.yaw)
        self.base.reset()
        self.odometry.reset()
        self.target_v = self.target_w = 0.0
        self.command_time = -math.inf
        self.collisions = 0
        self.in_contact = False
        self.distance_travelled = 0.0
        self._step_index = 0

    # --- control ---------------------------------------------------------------------------
    def command(self, v: float, w: float) -> bool:
        """Sets the velocity command (clamped to the limits when applied). A NaN or infinite
        command is rejected (returns False) and the previous one stays in force until it times out."""
        if not (math.isfinite(v) and math.isfinite(w)):
            return False
        self.target_v, self.target_w = float(v), float(w)
        self.command_time = self.time
        return True

    def step(self) -> StepResult:
        dt = self.dt
        timed_out = self.time - self.command_time > self.config.cmd_vel_timeout
        tv, tw = (0.0, 0.0) if timed_out else (self.target_v, self.target_w)
        v, w = self.base.update(tv, tw, dt)
        contact = None
        moved_v, moved_w = v, w
        if v != 0.0 or w != 0.0:
            nx, ny, nyaw = integrate_pose(self.x, self.y, self.yaw, v, w, dt)
            # (the planar caster does not see the robot's body, so its pybullet pose may lag while clear)
            if not (self._planar and self.bullet.surely_clear(nx, ny)):
                contact = self.bullet.robot_contact(nx, ny, nyaw)
            if contact is None:
                self.x, self.y, self.yaw = nx, ny, nyaw
            else:  # blocked: try turning in place, which frees a robot that grazes a wall
                ryaw = wrap_angle(self.yaw + w * dt)
                if w != 0.0 and self.bullet.robot_contact(self.x, self.y, ryaw) is None:
                    self.yaw = ryaw
                    moved_v = self.base.v = 0.0
                else:
                    moved_v = moved_w = 0.0
                    self.base.stop()
        new_collision = contact is not None and not self.in_contact
        if contact is not None:
            self.in_contact = True
        elif self.in_contact:  # a robot creeping along a wall is still in the same collision
            self.in_contact = self.bullet.near_world(self.x, self.y, self.yaw, CONTACT_RELEASE_M)
        if new_collision:
            self.collisions += 1
        self.distance_travelled += abs(moved_v) * dt
        self.odometry.update(moved_v, moved_w, dt)
        self.time += dt
        self._step_index += 1
        scan = None
        if self._step_index % self._steps_per_scan == 0:
            scan = self.scan()
        return StepResult(self.time, scan, self.time, new_collision, contact, timed_out)

    # --- sensing ---------------------------------------------------------------------------
    def laser_pose(self) -> tuple[float, float, float, float]:
        """The lidar's (x, y, z, yaw) in the world frame."""
        ox, oy, oz, oyaw = self.laser_offset
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return self.x + c * ox - s * oy, self.y + s * ox + c * oy, oz, self.yaw + oyaw

    def scan(self) -> np.ndarray:
        return self.lidar.cast(*self.laser_pose())

    @property
    def pose(self) -> tuple[float, float, float]:
        """Ground-truth pose in the world frame."""
        return self.x, self.y, self.yaw

    @property
    def velocity(self) -> tuple[float, float]:
        return self.base.v, self.base.w

    def close(self) -> None:
        self.bullet.close()
