#!/usr/bin/env python3
"""Regenerates config/*.yaml from the config dataclasses (the single source of every default).

Run after changing a default or a doc: python tools/gen_configs.py. test_config_files.py fails
when a file and its dataclass disagree.
"""
import sys
from pathlib import Path

PKG = Path(__file__).resolve().parents[1] / "catkin_ws" / "src" / "offload_nav"
sys.path.insert(0, str(PKG / "src"))

from offload_nav.cli.config_files import CONFIG_FILES  # noqa: E402
from offload_nav.core.params import commented_yaml  # noqa: E402

for name, (cls, title) in CONFIG_FILES.items():
    (PKG / "config" / name).write_text(commented_yaml(cls, title))
    print("wrote", PKG / "config" / name)
