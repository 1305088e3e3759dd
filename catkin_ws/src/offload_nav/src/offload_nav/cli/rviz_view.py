"""rviz framed on the whole world: writes a copy of an rviz config whose view is fitted to a world's
bounds, then runs rviz on it (the launch files' rviz node).

    rviz_view --world dead_end.yaml --config rviz/offload_nav.rviz [--start "[x, y, yaw]"] -- -f map

A static .rviz cannot frame every world, so the view is made at launch: a top-down orthographic view
(rviz/TopDownOrtho) centred on the world's bounds, its scale (pixels per metre) fitting them into the
3D view of the config's window, turned so the world's x axis points right. The fixed frame comes from
rviz's ``-f`` (else the config's): ``world`` (or ``<prefix>/world``) takes the world's coordinates, any
other frame (map, odom) is taken to sit at the start pose, where jackal_sim puts map. The same view is
saved as "Whole world" beside the config's other saved views ("Follow robot": Target Frame base_link),
one click away in the Views panel. The copy goes to ``$ROS_HOME/offload_nav/rviz/`` (atomically);
without ``--world`` rviz gets the config as it is.
"""
from __future__ import annotations

import argparse
import math
import os
import shlex
import sys
from pathlib import Path
from typing import Optional, Sequence

import yaml

from offload_nav.core.file_io import write_text_atomic
from offload_nav.core.paths import resolve

# rviz's window around its 3D view: the Displays panel (Qt keeps it >= ~340 px wide), menu, tool and status bars
PANEL_WIDTH_PX = 350
BARS_HEIGHT_PX = 90
MARGIN = 0.9          # of the 3D view the world's bounds take at most


def render_size(config: dict) -> tuple[int, int]:
    """The 3D view's size (px) in the config's window, estimated from its Width and Height."""
    geometry = config.get("Window Geometry") or {}
    width, height = int(geometry.get("Width", 1200)), int(geometry.get("Height", 740))
    return max(1, width - PANEL_WIDTH_PX), max(1, height - BARS_HEIGHT_PX)


def fit_view(bounds: Sequence[float], size: tuple[int, int], frame_pose=(0.0, 0.0, 0.0)) -> dict:
    """A TopDownOrtho view showing ``bounds`` (xmin, ymin, xmax, ymax in the world) whole in a 3D view of
    ``size`` px, for a fixed frame at ``frame_pose`` (x, y, yaw in the world): its X, Y (the world's
    centre in the fixed frame), Scale (px per m) and Angle (the world's x axis to the right)."""
    xmin, ymin, xmax, ymax = (float(v) for v in bounds)
    if not (xmax > xmin and ymax > ymin):
        raise ValueError(f"empty world bounds {list(bounds)}")
    fx, fy, fyaw = frame_pose
    cx, cy = (xmin + xmax) / 2 - fx, (ymin + ymax) / 2 - fy
    c, s = math.cos(fyaw), math.sin(fyaw)
    scale = MARGIN * min(size[0] / (xmax - xmin), size[1] / (ymax - ymin))
    return {"Class": "rviz/TopDownOrtho", "Name": "Whole world", "Target Frame": "<Fixed Frame>",
            "X": round(c * cx + s * cy, 3), "Y": round(-s * cx + c * cy, 3), "Scale": round(scale, 2),
            "Angle": round(-fyaw, 4) + 0.0}


def view_extent(view: dict, size: tuple[int, int]) -> tuple[float, float, float, float]:
    """The world rectangle (xmin, ymin, xmax, ymax) a fitted ``view`` of a fixed frame at the world's
    origin shows in a 3D view of ``size`` px (Angle 0)."""
    half_w, half_h = size[0] / view["Scale"] / 2, size[1] / view["Scale"] / 2
    return view["X"] - half_w, view["Y"] - half_h, view["X"] + half_w, view["Y"] + half_h


def fitted_config(config: dict, bounds: Sequence[float], frame: str, start=(0.0, 0.0, 0.0)) -> dict:
    """``config`` with its current view fitted to ``bounds`` in fixed frame ``frame`` (see the module's
    doc), saved too as "Whole world"; the other saved views are kept."""
    is_world = frame.split("/")[-1] == "world"
    view = fit_view(bounds, render_size(config), (0.0, 0.0, 0.0) if is_world else tuple(start))
    out = dict(config)
    manager = dict(out["Visualization Manager"])
    views = dict(manager.get("Views") or {})
    saved = [v for v in (views.get("Saved") or []) if v.get("Name") != view["Name"]]
    views["Current"] = dict(view, Name="Current View")
    views["Saved"] = [view] + saved
    manager["Views"] = views
    out["Visualization Manager"] = manager
    return out


def fixed_frame(rviz_args: Sequence[str], config: dict) -> str:
    """rviz's fixed frame: its ``-f``/``--fixed-frame`` argument, else the config's."""
    args = list(rviz_args)
    for i, a in enumerate(args):
        if a in ("-f", "--fixed-frame") and i + 1 < len(args):
            return args[i + 1]
        if a.startswith("--fixed-frame="):
            return a.split("=", 1)[1]
    return str(config["Visualization Manager"]["Global Options"].get("Fixed Frame", "map"))


def parse_start(text: str) -> Optional[tuple[float, float, float]]:
    """A launch file's ``[x, y, yaw]`` (``[]`` or empty: None)."""
    value = yaml.safe_load(text) if text.strip() else None
    if not value:
        return None
    if not (isinstance(value, list) and len(value) == 3):
        raise ValueError(f"--start: expected [x, y, yaw], got {text!r}")
    return tuple(float(v) for v in value)


def write_fitted(config_path: str, world_name: str, rviz_args: Sequence[str], start_text: str = "",
                 out_dir: Optional[Path] = None) -> Path:
    """Writes the fitted copy of ``config_path`` for ``world_name`` and returns its path."""
    from offload_nav.world import load_world
    config = yaml.safe_load(Path(config_path).read_text())
    start = parse_start(start_text)
    world = load_world(resolve(world_name, "worlds"), **({"start": start} if start else {}))
    frame = fixed_frame(rviz_args, config)
    fitted = fitted_config(config, world.bounds, frame, world.start)
    if out_dir is None:
        out_dir = Path(os.environ.get("ROS_HOME") or Path.home() / ".ros") / "offload_nav" / "rviz"
    out = out_dir / f"{Path(config_path).stem}_{world.name}.rviz"
    text = (f"# {Path(config_path).name} with its view fitted to world '{world.name}' "
            f"(bounds {list(world.bounds)}, fixed frame {frame}): written by rviz_view at launch\n")
    write_text_atomic(out, text + yaml.safe_dump(fitted, sort_keys=False, width=1 << 16))
    return out


def main(argv: Optional[Sequence[str]] = None) -> None:
    argv = list(sys.argv[1:] if argv is None else argv)
    ours, rviz_args = (argv[:argv.index("--")], argv[argv.index("--") + 1:]) if "--" in argv else (argv, [])
    # roslaunch appends __name:=... and __log:=...: rviz's, as a node
    rviz_args += [a for a in ours if a.startswith("__")]
    ours = [a for a in ours if not a.startswith("__")]
    parser = argparse.ArgumentParser(prog="rviz_view", description=__doc__.split("\n\n")[0])
    parser.add_argument("--config", required=True, help="the .rviz config to fit")
    parser.add_argument("--world", default="", help="world file (a name in worlds/ or a path); '' runs the config as it is")
    parser.add_argument("--start", default="", help="start pose [x, y, yaw] replacing the world's (as jackal_sim's ~start)")
    args = parser.parse_args(ours)
    config = args.config
    if args.world.strip():
        try:
            config = str(write_fitted(args.config, args.world, rviz_args, args.start))
        except (OSError, ValueError, KeyError, yaml.YAMLError) as exc:
            # rviz still opens, on the config as it is: a view is not worth losing rviz for
            print(f"rviz_view: cannot fit {args.config} to world {args.world!r} ({exc}); using it as it is",
                  file=sys.stderr)
    print(f"rviz_view: rviz -d {shlex.quote(config)} {' '.join(map(shlex.quote, rviz_args))}", flush=True)
    os.execvp("rviz", ["rviz", "-d", config, *rviz_args])
