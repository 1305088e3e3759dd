"""The core (everything outside offload_nav.nodes) imports without rospy or a master."""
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
for m in pkgutil.iter_modules(offload_nav.__path__):
    if m.name not in ('nodes', 'msg', 'srv'):
        importlib.import_module('offload_nav.' + m.name)
print('ok')
"""


def test_core_modules_import_without_ros():
    out = subprocess.run([sys.executable, "-c", BLOCK_ROS % str(SRC)], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().endswith("ok")
