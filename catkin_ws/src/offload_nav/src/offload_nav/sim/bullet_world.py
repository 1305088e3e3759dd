"""A pybullet facade: one DIRECT client per instance (no global connection), the world's static
geometry and the robot body.

All static obstacles are merged into one concave triangle mesh: Bullet ray-casts a mesh through its
BVH, so a 720-beam scan costs about 1 ms however many obstacles there are, where one body per
obstacle costs ~0.13 ms per body and scan. Cylinders and spheres are tessellated finely enough that
the surface error stays under 2 mm.
"""
from __future__ import annotations

import functools
import math
import os

import numpy as np

from offload_nav.sim.clearance import Clearance, body_reach
from offload_nav.sim.quiet_c import bullet_chatter_dropped
from offload_nav.world.model import Box, Cylinder, Sphere, World

with bullet_chatter_dropped():     # its build-time line
    import pybullet
    from pybullet_utils import bullet_client

MAX_SURFACE_ERROR = 0.002  # m: chord sagitta allowed when tessellating round obstacles
CONTACT_MARGIN = 0.1       # m beyond the chassis' boxes where a contact query is still asked


def _rotation(q) -> np.ndarray:
    x, y, z, w = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def _sides(radius: float) -> int:
    """Polygon sides for a circle of this radius within MAX_SURFACE_ERROR."""
    if radius <= MAX_SURFACE_ERROR:
        return 8
    return max(8, int(math.ceil(math.pi / math.acos(1.0 - MAX_SURFACE_ERROR / radius))))


class _Mesh:
    def __init__(self):
        self.vertices: list[np.ndarray] = []
        self.indices: list[int] = []
        self.count = 0

    def add(self, local_vertices: np.ndarray, faces: np.ndarray, center, orientation) -> None:
        world = local_vertices @ _rotation(orientation).T + np.asarray(center, dtype=float)
        self.vertices.append(world)
        self.indices.extend((faces + self.count).ravel().tolist())
        self.count += len(world)

    def prism(self, polygon: np.ndarray, half_height: float, center, orientation) -> None:
        """A closed prism of a convex polygon extruded along local z."""
        n = len(polygon)
        verts = np.vstack([np.column_stack([polygon, np.full(n, -half_height)]),
                           np.column_stack([polygon, np.full(n, half_height)])])
        i = np.arange(n)
        j = (i + 1) % n
        sides = np.concatenate([np.column_stack([i, j, n + j]), np.column_stack([i, n + j, n + i])])
        fan = np.arange(1, n - 1)
        caps = np.concatenate([np.column_stack([np.zeros(n - 2, int), fan + 1, fan]),
                               np.column_stack([np.full(n - 2, n), n + fan, n + fan + 1])])
        self.add(verts, np.concatenate([sides, caps]), center, orientation)

    def sphere(self, radius: float, center) -> None:
        n = _sides(radius)
        rings = max(4, n // 2)
        theta = np.linspace(0.0, math.pi, rings + 1)[1:-1]
        phi = np.linspace(0.0, 2 * math.pi, n, endpoint=False)
        ring_pts = [radius * np.column_stack([np.sin(t) * np.cos(phi), np.sin(t) * np.sin(phi),
                                              np.full(n, np.cos(t))]) for t in theta]
        verts = np.vstack([[0.0, 0.0, radius]] + ring_pts + [[0.0, 0.0, -radius]])
        faces = []
        bottom = len(verts) - 1
        for k in range(n):
            k2 = (k + 1) % n
            faces.append([0, 1 + k, 1 + k2])
            last = 1 + (len(theta) - 1) * n
            faces.append([bottom, last + k2, last + k])
            for r in range(len(theta) - 1):
                a, b = 1 + r * n, 1 + (r + 1) * n
                faces += [[a + k, b + k, b + k2], [a + k, b + k2, a + k2]]
        self.add(verts, np.asarray(faces), center, (0.0, 0.0, 0.0, 1.0))


def world_mesh(world: World) -> tuple[np.ndarray, list[int]]:
    """The world's obstacles as one triangle mesh (vertices N x 3, flat triangle indices)."""
    mesh = _Mesh()
    for ob in world.obstacles:
        if isinstance(ob, Box):
            hx, hy, hz = (s / 2.0 for s in ob.size)
            square = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]])
            mesh.prism(square, hz, ob.center, ob.orientation)
        elif isinstance(ob, Cylinder):
            phi = np.linspace(0.0, 2 * math.pi, _sides(ob.radius), endpoint=False)
            r = ob.radius
            mesh.prism(np.column_stack([r * np.cos(phi), r * np.sin(phi)]), ob.length / 2.0,
                       ob.center, ob.orientation)
        elif isinstance(ob, Sphere):
            mesh.sphere(ob.radius, ob.center)
        else:  # the loaders only produce the three kinds
            raise TypeError(f"unknown obstacle type {type(ob).__name__}")
    if not mesh.vertices:
        return np.zeros((0, 3)), []
    return np.vstack(mesh.vertices), mesh.indices


class BulletWorld:
    """The physics client, static world mesh and robot body of one simulator instance."""

    def __init__(self, world: World, urdf_path: str | os.PathLike):
        with bullet_chatter_dropped():     # its argv[0]= line
            self.client = bullet_client.BulletClient(connection_mode=pybullet.DIRECT)
        self.world_body = -1
        vertices, indices = self.mesh = world_mesh(world)   # also what the planar lidar slices
        if len(indices):
            shape = self.client.createCollisionShape(
                pybullet.GEOM_MESH, vertices=vertices.tolist(), indices=indices,
                flags=pybullet.GEOM_FORCE_CONCAVE_TRIMESH)
            self.world_body = self.client.createMultiBody(baseMass=0, baseCollisionShapeIndex=shape)
        self.robot = self.client.loadURDF(os.fspath(urdf_path), useFixedBase=False)
        info = self.client.getDynamicsInfo(self.robot, -1)
        # pybullet places a body by its inertial frame; keep the offset to place base_link itself
        self._com_pos, self._com_orn = info[3], info[4]
        self.place_robot(0.0, 0.0, 0.0)
        self.robot_reach = body_reach(self.client, self.robot, 0.0, 0.0)   # any yaw: a circle about base_link

    def place_robot(self, x: float, y: float, yaw: float) -> None:
        pos, orn = self.client.multiplyTransforms(
            (x, y, 0.0), (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)), self._com_pos, self._com_orn)
        self.client.resetBasePositionAndOrientation(self.robot, pos, orn)

    def robot_contact(self, x: float, y: float, yaw: float) -> tuple[float, float, float] | None:
        """Where the chassis would touch the world at this pose (a contact point), or None."""
        if self.world_body < 0:
            return None
        self.place_robot(x, y, yaw)
        points = self.client.getClosestPoints(self.robot, self.world_body, distance=0.0)
        for pt in points:
            if pt[8] <= 0.0:  # contactDistance: touching or penetrating
                return tuple(pt[5])
        return None

    @functools.cached_property
    def clearance(self) -> Clearance:
        """Built on first use: only a simulator with the planar caster asks (see :meth:`surely_clear`)."""
        return Clearance(*self.mesh)

    def surely_clear(self, x: float, y: float) -> bool:
        """Whether :meth:`robot_contact` is known to find nothing at (x, y), any yaw, without asking
        pybullet. It leaves the robot's body where it was, so only a caller that does not ray-cast
        against that body may skip on it."""
        return self.clearance.clear(x, y, self.robot_reach + CONTACT_MARGIN)

    def near_world(self, x: float, y: float, yaw: float, margin: float) -> bool:
        """Whether the chassis at this pose is within ``margin`` of any obstacle."""
        if self.world_body < 0:
            return False
        self.place_robot(x, y, yaw)
        return bool(self.client.getClosestPoints(self.robot, self.world_body, distance=margin))

    def close(self) -> None:
        if self.client is not None:
            try:
                self.client.disconnect()
            except pybullet.error:
                pass
            self.client = None

    def __del__(self):
        self.close()
