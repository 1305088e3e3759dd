"""The core imports without rospy or a master: everything but the nodes, the ROS adapters (ros/), the
messages and the two ROS command-line tools (log2bag writes bags, operator calls a service)."""
import subprocess
import sys
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"

BLOCK_ROS = """
import importlib.abc, sys
class Block(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path, target=None):
        if name.split('.')[0] in ('rospy', 'tf2_ros', 'roslib', 'rosgraph', 'genpy'):
            raise ImportError('ROS is blocked in this test: ' + name)
sys.meta_path.insert(0, Block())
sys.path.insert(0, %r)
import pkgutil, importlib, offload_nav
n = 0
for top in pkgutil.iter_modules(offload_nav.__path__):
    if top.name in ('nodes', 'ros', 'msg', 'srv'):
        continue
    mod = importlib.import_module('offload_nav.' + top.name)
    n += 1
    for sub in pkgutil.iter_modules(getattr(mod, '__path__', [])):
        if f'{top.name}.{sub.name}' in ('cli.log2bag', 'cli.operator_cli'):
            continue
        importlib.import_module(f'offload_nav.{top.name}.{sub.name}')
        n += 1
print(n, 'ok')
"""


def test_core_modules_import_without_ros():
    out = subprocess.run([sys.executable, "-c", BLOCK_ROS % str(SRC)], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().endswith("ok")
    assert int(out.stdout.split()[-2]) >= 50, out.stdout     # every subsystem's modules were imported
