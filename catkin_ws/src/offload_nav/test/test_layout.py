"""The package layout is the architecture: which subsystem may import which, ROS only in the adapters
(ros/), the nodes and the CLIs, no import circles (every import counts, also those inside functions);
nodes/ holds the nodes, cli/ the command-line tools. And the tests' own layout: helpers in
test/support/, each graph test's checks named after it."""
import ast
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[1]
SRC = PKG / "src" / "offload_nav"
TEST = PKG / "test"
ROS = {"rospy", "tf2_ros", "actionlib", "rosgraph", "rosnode", "roslib", "rosbag", "genpy", "rostest",
       "geometry_msgs", "sensor_msgs", "nav_msgs", "std_msgs", "std_srvs", "visualization_msgs",
       "move_base_msgs", "actionlib_msgs", "rosgraph_msgs", "tf2_msgs", "interactive_markers"}
MESSAGES = {"msg", "srv"}     # offload_nav.msg / .srv: generated ROS messages and services
SUBSYSTEMS = ("world", "sim", "slam", "net", "nav")
ROS_FREE = ("core", *SUBSYSTEMS, "agents", "offload")
ALLOWED = {   # subpackage -> the subpackages it may import (besides itself)
    "core": set(),
    "world": {"core", "nav"},     # the world generator checks its paths with the global planner
    **{s: {"core", "world"} for s in SUBSYSTEMS if s not in ("world", "nav")},
    "nav": {"core"},              # not world: world imports nav
    "agents": {"core"},
    "offload": {"core", "world", "sim", "slam", "net", "nav", "agents"},
    "ros": {*ROS_FREE, *MESSAGES},                  # the ROS adapters
    "nodes": {*ROS_FREE, "ros", *MESSAGES},
    "cli": {*ROS_FREE, "ros", *MESSAGES},
}
USES_ROS = {"ros", "nodes", "cli"}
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
        if root in ROS and own not in USES_ROS:
            bad.append(f"line {line}: {target} (ROS outside {', '.join(f'{u}/' for u in sorted(USES_ROS))})")
        if root == "argparse" and own != "cli":
            bad.append(f"line {line}: argparse (a command line belongs in cli/)")
        if root != "offload_nav" or target == "offload_nav":
            continue
        other = subsystem(target)
        if other in NATIVE:
            if own not in NATIVE[other]:
                bad.append(f"line {line}: {target} (the C++ module belongs to {NATIVE[other]})")
        elif other != own and other not in ALLOWED.get(own, set()):
            bad.append(f"line {line}: {target} ({own} may import {sorted(ALLOWED.get(own, set())) or 'nothing'})")
        elif other == own == "nodes" and target != name:
            bad.append(f"line {line}: {target} (a node imports no other node: what two share is an adapter in ros/)")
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


# --- nodes/, ros/, cli/ and what installs them ---------------------------------------------------

def script_mains() -> dict:
    """scripts/<name> -> the modules it imports ``main`` from."""
    out = {}
    for f in sorted((PKG / "scripts").iterdir()):
        tree = ast.parse(f.read_text(), str(f))
        out[f.name] = [n.module for n in ast.walk(tree)
                       if isinstance(n, ast.ImportFrom) and any(a.name == "main" for a in n.names)]
    return out


SCRIPTS = script_mains()


@pytest.mark.parametrize("script", sorted(SCRIPTS))
def test_every_script_starts_a_node_or_a_command_line_tool(script):
    """scripts/<name> runs the main of nodes/<name>_node.py (a node) or of a module in cli/ (a tool)."""
    mains = SCRIPTS[script]
    assert len(mains) == 1, f"scripts/{script} imports main from {mains or 'nothing'}, not from one module"
    target = mains[0]
    assert target in MODULES, f"scripts/{script}: {target} is no module of the package"
    assert target == f"offload_nav.nodes.{script}_node" or subsystem(target) == "cli", \
        f"scripts/{script} runs {target}: a node's script runs offload_nav.nodes.{script}_node, a tool's a cli/ module"


def test_nodes_holds_only_the_nodes():
    """Every module in nodes/ is a node a script starts: what nodes share is an adapter (ros/), a
    command-line tool lives in cli/."""
    started = {m for mains in SCRIPTS.values() for m in mains}
    stray = sorted(m for m in MODULES if subsystem(m) == "nodes" and m != "offload_nav.nodes" and m not in started)
    assert not stray, f"nodes/ holds modules no script starts (adapters belong in ros/, tools in cli/): {stray}"


@pytest.mark.parametrize("name", sorted(m for m in MODULES if subsystem(m) == "ros" and m != "offload_nav.ros"))
def test_every_adapter_speaks_ros(name):
    """A module in ros/ imports ROS (rospy, a message package or offload_nav's messages); one that does
    not is ROS-free and belongs in its subsystem, where the training env can use it."""
    targets = [t for t, _ in imports_of(name, MODULES[name])]
    assert any(t.split(".")[0] in ROS or (t.startswith("offload_nav.") and subsystem(t) in MESSAGES)
               for t in targets), f"{MODULES[name]} imports no ROS: move it out of ros/ ({targets})"


def test_setup_py_installs_every_subpackage():
    """catkin installs the packages setup.py lists: they must be the folders of src/offload_nav."""
    tree = ast.parse((PKG / "setup.py").read_text())
    assign = next(n for n in tree.body if isinstance(n, ast.Assign) and getattr(n.targets[0], "id", "") == "PACKAGES")
    listed = eval(compile(ast.Expression(assign.value), "setup.py", "eval"))     # the repository's own setup.py
    on_disk = ["offload_nav"] + [f"offload_nav.{d.name}" for d in sorted(SRC.iterdir()) if (d / "__init__.py").is_file()]
    assert sorted(listed) == sorted(on_disk), f"setup.py PACKAGES {sorted(listed)}; src/offload_nav holds {on_disk}"


# --- the tests' own layout -----------------------------------------------------------------------

GRAPH_DIRS = ("graph", "graph_bench")     # rostest graph tests (`make test`) and the graph benches


def test_test_helpers_live_in_support():
    """test/ holds the tests (test_*.py) and conftest.py; what they share is a module of test/support/."""
    stray = sorted(p.name for p in TEST.glob("*.py") if not p.name.startswith("test_") and p.name != "conftest.py")
    assert not stray, f"helpers outside test/support/: {stray}"
    assert (TEST / "support" / "__init__.py").is_file(), "test/support/ is no package"


def checks_run_by(test_file: Path) -> list:
    """The offload_nav scripts a .test runs as its tests (<test pkg="offload_nav" type="...">)."""
    import xml.etree.ElementTree as ET
    return [t.get("type") for t in ET.parse(test_file).getroot().iter("test") if t.get("pkg") == "offload_nav"]


@pytest.mark.parametrize("folder", GRAPH_DIRS)
def test_graph_checks_are_named_after_their_test_file(folder):
    """test/<folder>/<name>.test runs <name>_checks.py beside it (one of two: <name>_<what>_checks.py;
    a variant <name>_<variant>.test may run <name>_checks.py with other params), an executable; the
    folder holds nothing else (the checks' helpers are in test/support/)."""
    d, run, bad = TEST / folder, set(), []
    for test_file in sorted(d.glob("*.test")):
        for script in checks_run_by(test_file):
            own = re.fullmatch(rf"{re.escape(test_file.stem)}(_[a-z0-9]+)*_checks\.py", script)
            variant = test_file.stem.startswith(script.removesuffix("_checks.py") + "_")
            if not (own or variant):
                bad.append(f"{test_file.name} runs {script}, not {test_file.stem}[_<what>]_checks.py")
            elif not (d / script).is_file():
                bad.append(f"{test_file.name} runs {script}, which is not in {folder}/")
            elif not os.access(d / script, os.X_OK):
                bad.append(f"{folder}/{script} is not executable (rostest runs it as a program)")
            run.add(script)
    bad += [f"{folder}/{p.name}: neither a .test nor the checks one runs" for p in sorted(d.iterdir())
            if p.is_file() and p.suffix != ".test" and p.name not in run]
    assert not bad, "\n".join(bad)


CHECK_SCRIPTS = sorted(p for d in GRAPH_DIRS for p in (TEST / d).glob("*_checks.py"))


@pytest.mark.skipif("ROS_PACKAGE_PATH" not in os.environ, reason="the checks import offload_nav's messages: "
                    "source env.sh")
@pytest.mark.parametrize("script", CHECK_SCRIPTS, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_graph_checks_find_their_helpers(script, tmp_path):
    """A check script's imports resolve as they do under rostest: run as a program of its own (its folder
    first on sys.path, not test/) in a fresh process; its tests are defined, not run."""
    code = f"import runpy, sys; sys.path[0] = {str(script.parent)!r}; runpy.run_path({str(script)!r}, run_name='checks')"
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, f"{script} does not import as a program:\n{out.stderr[-3000:]}"
