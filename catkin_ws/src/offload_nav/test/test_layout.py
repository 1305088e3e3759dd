"""The package layout is the architecture: which subsystem may import which, ROS only in nodes/, no
import circles (every import counts, also those inside functions)."""
import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "offload_nav"
ROS = {"rospy", "tf2_ros", "actionlib", "rosgraph", "rosnode", "roslib", "rosbag", "genpy", "rostest",
       "geometry_msgs", "sensor_msgs", "nav_msgs", "std_msgs", "std_srvs", "visualization_msgs",
       "move_base_msgs", "actionlib_msgs", "rosgraph_msgs", "tf2_msgs", "interactive_markers"}
SUBSYSTEMS = ("world", "sim", "slam", "net", "nav")
ALLOWED = {   # subpackage -> the subpackages it may import (besides itself)
    "core": set(),
    "world": {"core"},
    **{s: {"core", "world"} for s in SUBSYSTEMS if s != "world"},
    "agents": {"core"},
    "offload": {"core", "world", "sim", "slam", "net", "nav", "agents"},
    "cli": {"core", "world", "sim", "slam", "net", "nav", "agents", "offload", "nodes"},
    "nodes": {"core", "world", "sim", "slam", "net", "nav", "agents", "offload", "msg", "srv"},
}
NATIVE = {"_slam_core": {"slam"}, "_planner_core": {"nav"}, "_nav_core": {"nav"}, "_sim_core": {"sim"}}    # the C++ modules and who may load them


def modules():
    out = {}
    for f in sorted(SRC.rglob("*.py")):
        parts = list(f.relative_to(SRC.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = f
    return out


MODULES = modules()


def imports_of(name: str, path: Path):
    """(imported module, line) of every import in the file, relative ones resolved."""
    tree = ast.parse(path.read_text(), str(path))
    pkg = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                yield a.name, node.lineno
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                base = ".".join(pkg[:len(pkg) - node.level + 1] + ([base] if base else []))
            for a in node.names:   # `from offload_nav.x import y`: y may be a module
                sub = f"{base}.{a.name}"
                yield (sub if sub in MODULES or sub.split(".")[-1] in NATIVE else base), node.lineno


def subsystem(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def test_every_module_lives_in_a_subsystem():
    top = [m for m in MODULES if m.count(".") == 1 and m.split(".")[1] not in ALLOWED]
    assert not top, f"modules outside the subsystem folders {sorted(ALLOWED)}: {top}"


@pytest.mark.parametrize("name", sorted(MODULES))
def test_imports_follow_the_layers(name):
    own = subsystem(name)
    bad = []
    for target, line in imports_of(name, MODULES[name]):
        root = target.split(".")[0]
        if root in ROS and own != "nodes":
            bad.append(f"line {line}: {target} (ROS outside nodes/)")
        if root != "offload_nav" or target == "offload_nav":
            continue
        other = subsystem(target)
        if other in NATIVE:
            if own not in NATIVE[other]:
                bad.append(f"line {line}: {target} (the C++ module belongs to {NATIVE[other]})")
        elif other != own and other not in ALLOWED.get(own, set()):
            bad.append(f"line {line}: {target} ({own} may import {sorted(ALLOWED.get(own, set())) or 'nothing'})")
    assert not bad, f"{MODULES[name]}:\n" + "\n".join(bad)


def test_no_import_circles():
    graph = {m: {t for t, _ in imports_of(m, p) if t in MODULES and t != m} for m, p in MODULES.items()}
    index, low, stack, on, cycles = {}, {}, [], set(), []

    def visit(v):      # Tarjan's strongly connected components
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                cycles.append(sorted(comp))
    for m in graph:
        if m not in index:
            visit(m)
    assert not cycles, f"import circles: {cycles}"


def test_test_only_code_is_not_shipped():
    for path in SRC.rglob("*.py"):
        text = path.read_text()
        assert "toy_envs" not in text and "def world_grid" not in text and "def rss_bytes" not in text, path
