"""Every config/*.yaml agrees with its dataclass: same keys, same defaults, each key documented."""
from pathlib import Path

import pytest
import yaml

from offload_nav.config_files import CONFIG_FILES
from offload_nav.params import load_yaml, to_dict

CONFIG_DIR = Path(__file__).resolve().parents[1] / "config"


@pytest.mark.parametrize("name", sorted(CONFIG_FILES))
def test_config_file_matches_dataclass(name):
    cls, _ = CONFIG_FILES[name]
    path = CONFIG_DIR / name
    data = yaml.safe_load(path.read_text())
    assert data == to_dict(cls()), f"{path} disagrees with {cls.__name__}: run tools/gen_configs.py"
    assert to_dict(load_yaml(cls, path)) == to_dict(cls())


@pytest.mark.parametrize("name", sorted(CONFIG_FILES))
def test_every_key_has_a_comment(name):
    lines = (CONFIG_DIR / name).read_text().splitlines()
    for i, line in enumerate(lines):
        if line and not line.startswith("#"):
            assert i > 0 and lines[i - 1].startswith("# "), f"{name}: '{line}' has no comment above it"
