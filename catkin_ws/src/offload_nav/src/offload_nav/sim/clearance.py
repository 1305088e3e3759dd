"""Where the chassis surely touches nothing: a lower bound on a point's distance to the world.

The simulator asks pybullet for contacts at every moving step, and most steps are far from any
obstacle. :class:`Clearance` rasterises the world mesh's triangles, projected on the ground plane
(every height: an overhang counts as if it reached the floor), and holds the distance of each cell
to the nearest covered one, less the rasterisation's worst error. Where that bound exceeds the
chassis' reach, pybullet's answer is known to be "no contact", so asking is skipped and the result
is the same.
"""
from __future__ import annotations

import math

import cv2
import numpy as np

CELL = 0.05          # m: raster resolution
PAD = 2.0            # m of raster around the mesh; beyond it nothing is known to be clear
SHIFT = 8            # OpenCV's fixed-point bits for sub-pixel vertices


class Clearance:
    """``clear(x, y, reach)``: True only if every point of the world mesh lies farther than ``reach``
    from (x, y) in the ground plane."""

    def __init__(self, vertices: np.ndarray, indices, cell: float = CELL):
        self.cell = cell
        tris = np.asarray(indices, dtype=np.int64).reshape(-1, 3)
        if not len(tris):
            self.distance = None
            return
        xy = np.asarray(vertices, dtype=np.float64)[:, :2]
        self.x0, self.y0 = xy.min(axis=0) - PAD
        w, h = (np.ceil((xy.max(axis=0) + PAD - (self.x0, self.y0)) / cell).astype(int) + 1)
        free = np.ones((h, w), dtype=np.uint8)
        # pixel (c, r) is centred on (x0 + c * cell, y0 + r * cell): OpenCV's integer pixel centres
        pts = np.round((xy[tris] - (self.x0, self.y0)) / cell * (1 << SHIFT)).astype(np.int32)
        cv2.polylines(free, list(pts), True, 0, 1, cv2.LINE_8, SHIFT)      # every edge, thin faces too
        a, b = xy[tris[:, 1]] - xy[tris[:, 0]], xy[tris[:, 2]] - xy[tris[:, 0]]
        doubled = np.abs(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0])              # twice the projected area
        for t in pts[doubled > 0.25 * cell * cell]:                         # the faces with an area
            cv2.fillConvexPoly(free, t, 0, cv2.LINE_8, SHIFT)
        dist = cv2.distanceTransform(free, cv2.DIST_L2, cv2.DIST_MASK_PRECISE).astype(np.float64) * cell
        # a point is within half a cell diagonal of its cell's centre, and every point of the mesh within
        # a cell diagonal of a covered centre (Bresenham lines and filled spans): both come off, and a cell more
        self.distance = dist - (1.5 * math.sqrt(2.0) + 1.0) * cell

    def clear(self, x: float, y: float, reach: float) -> bool:
        if self.distance is None:
            return True
        c = math.floor((x - self.x0) / self.cell + 0.5)
        r = math.floor((y - self.y0) / self.cell + 0.5)
        h, w = self.distance.shape
        return 0 <= r < h and 0 <= c < w and self.distance[r, c] > reach


def body_reach(client, body: int, x: float, y: float) -> float:
    """The farthest any part of ``body`` (its links' axis-aligned boxes, which include Bullet's
    margins) reaches from (x, y) in the ground plane, as the body is placed now."""
    reach = 0.0
    for link in range(-1, client.getNumJoints(body)):
        lo, hi = client.getAABB(body, link)
        for cx in (lo[0], hi[0]):
            for cy in (lo[1], hi[1]):
                reach = max(reach, math.hypot(cx - x, cy - y))
    return reach
