"""``rosrun offload_nav worldgen FAMILY --seed N [--count K] --out DIR``: seeded worlds as YAML files.

    worldgen shelf_aisles --seed 0 --count 5 --out /tmp/worlds --png
    worldgen clutter --seed 7 --density 0.2 --out /tmp/worlds

Writes ``DIR/<family>_<seed>.yaml`` for seeds N .. N+K-1 (each atomically), worlds that ``load_world``,
the launch files' ``world`` arg and the training env read; with ``--png`` also ``<family>_<seed>.png``, the
world's true grid (free white, occupied black, outside the bounds grey) with the checked path (blue),
start (green), goal (red) and the network's edge (orange). Each world has a path for the padded
footprint (see offload_nav.world.generate). ``worldgen FAMILY --help`` lists the family's parameters.
"""
from __future__ import annotations

import argparse
import dataclasses
import math
import sys
from pathlib import Path

import numpy as np

from offload_nav.core.params import ConfigError, field_docs
from offload_nav.core.png import write_png
from offload_nav.world import generate as generate_module
from offload_nav.world.generate import FAMILIES, Generated, generated, padded_path, write_world
from offload_nav.world.model import WorldError
from offload_nav.world.raster import OCCUPIED, true_grid

PROG = "worldgen"
MAX_COUNT = 10000


def build_parser() -> argparse.ArgumentParser:
    doc = __doc__
    p = argparse.ArgumentParser(prog=PROG, description=doc.split("\n\n")[0].split("``: ", 1)[1],
                                epilog=doc.split("\n\n", 1)[1], formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="family", required=True, metavar="FAMILY",
                           help=f"the world family: {', '.join(FAMILIES)}")
    for name, (cls, _) in FAMILIES.items():
        about = _family_help(generate_module.__doc__ or "", name)
        f = sub.add_parser(name, help=about, description=about)
        f.add_argument("--seed", type=int, required=True, metavar="N", help="the first seed (an integer >= 0)")
        f.add_argument("--count", type=int, default=1, metavar="K", help="worlds to write, seeds N .. N+K-1 (default 1)")
        f.add_argument("--out", type=Path, required=True, metavar="DIR", help="folder for the world files (created)")
        f.add_argument("--png", action="store_true", help="also write a PNG preview of each world's true grid")
        params = f.add_argument_group(f"{name} parameters")
        docs = field_docs(cls)
        for fld in dataclasses.fields(cls):
            default = getattr(cls(), fld.name)
            params.add_argument(f"--{fld.name.replace('_', '-')}", dest=fld.name, type=type(default), default=None,
                                metavar=type(default).__name__.upper(), help=f"{docs[fld.name]} (default {default:g})")
    return p


def _family_help(doc: str, name: str) -> str:
    """The family's paragraph of the generator's docstring, on one line."""
    lines, on = [], False
    for line in doc.splitlines():
        if line.startswith(f"``{name}``"):
            on, line = True, line[len(name) + 4:]
        elif on and (line.startswith("``") or not line.strip()):
            break
        if on:
            lines.append(line.strip())
    return " ".join(lines)


def preview(g: Generated) -> np.ndarray:
    """RGB image of the world's true grid with its checked path, start, goal and network edge (north up)."""
    grid = true_grid(g.world)
    img = np.full(grid.data.shape + (3,), 255, dtype=np.uint8)
    img[grid.data < 0] = (170, 170, 170)
    img[grid.data == OCCUPIED] = (0, 0, 0)
    res, h, w = grid.resolution, grid.height, grid.width

    def put(x, y, colour, radius=0):
        r, c = grid.world_to_cell(np.asarray(x, float), np.asarray(y, float))
        for dr in range(-radius, radius + 1):
            for dc in range(-radius, radius + 1):
                rr, cc = np.atleast_1d(r + dr), np.atleast_1d(c + dc)
                ok = grid.contains_cell(rr, cc)
                img[rr[ok], cc[ok]] = colour

    net = g.world.network
    if net is not None:
        a = np.linspace(0.0, 2 * math.pi, int(2 * math.pi * net.range / res) + 8)
        put(net.access_point[0] + net.range * np.cos(a), net.access_point[1] + net.range * np.sin(a), (255, 140, 0))
        put(*net.access_point, (255, 140, 0), 2)
    plan = padded_path(g.world, g.params["clearance"])
    if plan.ok:
        put(plan.path[:, 0], plan.path[:, 1], (40, 90, 255), 1)
    put(*g.world.start[:2], (0, 170, 0), 3)
    put(*g.world.goal, (220, 0, 0), 3)
    return img[::-1]


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    params = {k: getattr(args, k) for k in (f.name for f in dataclasses.fields(FAMILIES[args.family][0]))
              if getattr(args, k) is not None}
    if args.seed < 0 or not 1 <= args.count <= MAX_COUNT:
        print(f"{PROG}: error: need --seed >= 0 and 1 <= --count <= {MAX_COUNT}, got {args.seed} and {args.count}",
              file=sys.stderr)
        return 2
    for seed in range(args.seed, args.seed + args.count):
        try:
            g = generated(args.family, seed, **params)
        except (ConfigError, WorldError) as exc:
            print(f"{PROG}: error: {exc}", file=sys.stderr)
            return 1
        path = write_world(args.out / f"{args.family}_{seed}.yaml", g)
        what = f"{path} (sub-seed {g.attempt}, {len(g.world.obstacles)} obstacles, path {g.path_length:g} m)"
        if args.png:
            png = args.out / f"{args.family}_{seed}.png"
            write_png(png, preview(g))
            what += f" and {png}"
        print(f"wrote {what}", flush=True)
    return 0
