"""Every config/*.yaml agrees with its dataclass: same keys, same defaults, each key documented."""
import dataclasses
from pathlib import Path

import pytest
import yaml

from offload_nav.cli.config_files import CONFIG_FILES
from offload_nav.core.params import ConfigError, from_mapping, load_yaml, to_dict

from support.reliability_log import FIELDS, module_tally

COUNTS = dict.fromkeys(FIELDS, 0)
_tally = module_tally("out_of_range_params", COUNTS)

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


def out_of_range_values(f):
    """Values just outside a field's declared bounds (and of a wrong type)."""
    m = f.metadata
    default = f.default if f.default is not dataclasses.MISSING else f.default_factory()
    bad = []
    if isinstance(default, bool):
        return ["yes", 1]
    if isinstance(default, (int, float)):
        step = 1 if isinstance(default, int) else 1e-6 * max(1.0, abs(m["lo"] or 0), abs(m["hi"] or 0))
        if m.get("lo") is not None:
            bad.append(m["lo"] if m.get("lo_open") else type(default)(m["lo"] - step))
        if m.get("hi") is not None:
            bad.append(type(default)(m["hi"] + step))
        bad.append("12")
        if isinstance(default, float):
            bad.append(float("nan"))
    elif m.get("choices") is not None:
        bad.append("no-such-choice")
    return bad


CASES = [(name, f.name, v) for name, (cls, _) in sorted(CONFIG_FILES.items())
         for f in dataclasses.fields(cls) for v in out_of_range_values(f)]


@pytest.mark.reliability
@pytest.mark.parametrize("name, field, value", CASES, ids=[f"{n}:{f}={v!r}" for n, f, v in CASES])
def test_out_of_range_or_mistyped_param_is_refused_with_its_name(name, field, value):
    cls, _ = CONFIG_FILES[name]
    with pytest.raises(ConfigError, match=rf"parameter '{field}'"):
        from_mapping(cls, {field: value}, f"/node ~params ({name})")
    COUNTS["inputs"] += 1


def test_unknown_param_is_refused_with_the_known_ones():
    cls, _ = CONFIG_FILES["costmap.yaml"]
    with pytest.raises(ConfigError, match=r"unknown parameter\(s\) \['inflation_radiuss'\].*inflation_radius"):
        from_mapping(cls, {"inflation_radiuss": 0.5}, "/navigator ~params")
