"""Property tests: whatever a world file holds, the loaders return a World or raise WorldError.

Arbitrary values alone mostly stop at the first check (top level not a mapping, unknown key), so the
strategies also use the real keys and mutate a valid world one field at a time, to reach the
deeper checks.
"""
import math
import os
import tempfile

import yaml
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from offload_nav.world.model import Box, Cylinder, Sphere, World, WorldError

from offload_nav.world import load_world
from offload_nav.world.sdf_loader import load_world_sdf, parse_sdf
from offload_nav.world.yaml_loader import GEOMETRY_KEYS, META_KEYS, load_world_yaml, parse_world_dict

from support.reliability_log import FIELDS, module_tally

pytestmark = pytest.mark.reliability
COUNTS = dict.fromkeys(FIELDS, 0)
_tally = module_tally("world_parser_fuzz", COUNTS)


# WORLD_FUZZ_EXAMPLES=5000 for a longer hunt; the default keeps each test to a few seconds.
FUZZ = settings(max_examples=int(os.environ.get("WORLD_FUZZ_EXAMPLES", "200")), deadline=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
TMP = tempfile.mkdtemp(prefix="world_fuzz_")

scalars = st.one_of(st.none(), st.booleans(), st.integers(-10**30, 10**30),
                    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=8))
values = st.recursive(
    scalars,
    lambda inner: st.lists(inner, max_size=6) | st.dictionaries(
        st.sampled_from(["center", "radius", "celsius", "access_point", "range", "zones",
                         "ambient", "optimal", "bandwidth", "interferers"]) | st.text(max_size=5),
        inner, max_size=5),
    max_leaves=25)
anything = scalars | values          # `values` alone is nearly always a list or dict
numberish = st.one_of(st.integers(-20, 20), st.floats(-20, 20), scalars)
number_lists = st.lists(st.lists(numberish, max_size=6), max_size=5)
world_dicts = st.dictionaries(st.sampled_from(META_KEYS + GEOMETRY_KEYS) | st.text(max_size=4),
                              anything | number_lists, max_size=9)

VALID = {"name": "v", "bounds": [0, 0, 10, 10], "walls": [[2, 2, 2, 8]],
         "boxes": [[5, 5, 1, 1, 0.3]], "cylinders": [[8, 8, 0.3]], "start": [1, 1, 0],
         "goal": [9, 1], "network": {"access_point": [1, 1], "range": 5},
         "temperature": {"ambient": 20, "zones": [{"center": [1, 1], "radius": 1, "celsius": 30}]}}


def check_world(w):
    """Invariants of every World the loaders hand out."""
    assert isinstance(w, World)
    xmin, ymin, xmax, ymax = w.bounds
    assert xmin < w.start[0] < xmax and ymin < w.start[1] < ymax
    assert xmin < w.goal[0] < xmax and ymin < w.goal[1] < ymax
    for ob in w.obstacles:
        assert all(math.isfinite(c) for c in ob.center)
        if isinstance(ob, Box):
            assert all(s > 0 and math.isfinite(s) for s in ob.size)
        elif isinstance(ob, Cylinder):
            assert ob.radius > 0 and ob.length > 0
        else:
            assert isinstance(ob, Sphere) and ob.radius > 0


def world_or_error(fn, *args, **kwargs):
    try:
        w = fn(*args, **kwargs)
    except WorldError as exc:
        assert str(exc), "empty error message"
        return None
    check_world(w)
    return w


@FUZZ
@given(anything | world_dicts)
def test_yaml_dict_world_or_error(data):
    COUNTS["inputs"] += 1
    world_or_error(parse_world_dict, data, "fuzz.yaml")


@FUZZ
@given(st.sampled_from(sorted(VALID)), anything | number_lists)
def test_yaml_mutated_field_world_or_error(key, value):
    COUNTS["inputs"] += 1
    world_or_error(parse_world_dict, {**VALID, key: value}, "fuzz.yaml")


@FUZZ
@given(st.sampled_from(sorted(VALID)), st.integers(0, 5), numberish | values)
def test_yaml_mutated_item_world_or_error(key, index, value):
    COUNTS["inputs"] += 1
    """Replaces one element inside a field (a coordinate, a wall, a network parameter)."""
    data = yaml.safe_load(yaml.safe_dump(VALID))
    target = data[key]
    if isinstance(target, list) and target:
        if isinstance(target[0], list) and index % 2:
            target = target[0]
        target[index % len(target)] = value
    elif isinstance(target, dict):
        target[sorted(target)[index % len(target)]] = value
    else:
        data[key] = value
    world_or_error(parse_world_dict, data, "fuzz.yaml")


@FUZZ
@given(st.text(max_size=200) | st.binary(max_size=200).map(lambda b: b.decode("latin-1")))
def test_yaml_text_world_or_error(text):
    COUNTS["inputs"] += 1
    path = os.path.join(TMP, "fuzz.yaml")
    with open(path, "w", encoding="utf-8", errors="surrogatepass") as fh:
        fh.write(text)
    world_or_error(load_world_yaml, path)


# --- SDF -------------------------------------------------------------------------------------------

TAGS = ["sdf", "world", "model", "static", "pose", "link", "collision", "geometry", "box", "size",
        "cylinder", "radius", "length", "sphere", "plane", "mesh", "include", "uri", "light"]
xml_text = st.text(st.characters(min_codepoint=32, max_codepoint=126), max_size=6)
num_text = st.floats(-5, 5).map(repr) | st.sampled_from(["0", "-1", "nan", "inf", "1e400", "x"])
vec_text = st.lists(num_text, max_size=7).map(" ".join)
# Mostly well-formed values, so that most documents get past the first check.
pose6 = st.lists(st.floats(-5, 5), min_size=6, max_size=6).map(lambda v: " ".join(map(repr, v)))
size3 = st.lists(st.floats(0.01, 3), min_size=3, max_size=3).map(lambda v: " ".join(map(repr, v)))
TEXTS = st.sampled_from(["true", "1", "0", "model://sun", "model://x", ""]) | vec_text | xml_text


def _escape(text):
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")


xml_trees = st.recursive(
    st.tuples(st.sampled_from(TAGS), TEXTS, st.just([])),
    lambda inner: st.tuples(st.sampled_from(TAGS), TEXTS, st.lists(inner, max_size=4)),
    max_leaves=20)


def render(tree):
    tag, text, children = tree
    return f"<{tag} name='n'>{_escape(text)}{''.join(render(c) for c in children)}</{tag}>"


# SDF-shaped models reach the pose and geometry code; random trees alone rarely do. Each part is
# built from a well-formed strategy or a broken one (bad numbers, arities, shapes, subtrees).
pos_text = st.floats(0.01, 3).map(repr)
good_shapes = st.one_of(
    size3.map(lambda t: f"<box><size>{t}</size></box>"),
    st.tuples(pos_text, pos_text).map(
        lambda rl: f"<cylinder><radius>{rl[0]}</radius><length>{rl[1]}</length></cylinder>"),
    pos_text.map(lambda r: f"<sphere><radius>{r}</radius></sphere>"))
bad_shapes = st.one_of(
    vec_text.map(lambda t: f"<box><size>{t}</size></box>"),
    st.tuples(num_text, num_text).map(
        lambda rl: f"<cylinder><radius>{rl[0]}</radius><length>{rl[1]}</length></cylinder>"),
    num_text.map(lambda r: f"<sphere><radius>{r}</radius></sphere>"),
    st.sampled_from(["<plane><normal>0 0 1</normal></plane>", "<mesh><uri>m</uri></mesh>",
                     "<capsule/>", "<box/>"]),
    xml_trees.map(render))
good_poses = st.just("") | pose6.map(lambda t: f"<pose>{t}</pose>") | st.sampled_from(
    ['<pose degrees="true">0 0 0 0 0 90</pose>',
     '<pose rotation_format="quat_xyzw">0 0 0 0.3 0 0 1</pose>'])
bad_poses = vec_text.map(lambda t: f"<pose>{t}</pose>") | st.sampled_from(
    ['<pose rotation_format="quat_xyzw">0 0 0 0 0 0 0</pose>', '<pose relative_to="x">0 0 0 0 0 0</pose>'])


def sdf_models(shapes, poses, statics):
    collisions = st.tuples(poses, st.lists(shapes, min_size=1, max_size=1)).map(
        lambda pg: f"<collision name='c'>{pg[0]}<geometry>{''.join(pg[1])}</geometry></collision>")
    links = st.tuples(poses, st.lists(collisions, max_size=3)).map(
        lambda pc: f"<link name='l'>{pc[0]}{''.join(pc[1])}</link>")
    return st.tuples(statics, poses, st.lists(links, max_size=3)).map(
        lambda m: f"<model name='m'><static>{m[0]}</static>{m[1]}{''.join(m[2])}</model>")


good_models = sdf_models(good_shapes, good_poses, st.sampled_from(["true", "1"]))
bad_models = sdf_models(good_shapes | bad_shapes, good_poses | bad_poses,
                        st.sampled_from(["true", "false", "", "yes"]))
includes = st.sampled_from(["model://sun", "model://ground_plane", "model://x", ""]).map(
    lambda u: f"<include><uri>{u}</uri></include>")
world_parts = st.one_of(st.lists(good_models, max_size=4),
                        st.lists(st.one_of(good_models, bad_models, includes,
                                           xml_trees.map(render)), max_size=5))


@FUZZ
@given(st.binary(max_size=300) | st.text(max_size=300).map(lambda s: s.encode("utf-8", "replace")))
def test_sdf_bytes_world_or_error(data):
    COUNTS["inputs"] += 1
    try:
        parse_sdf(data, "fuzz.sdf")
    except WorldError:
        pass


@FUZZ
@given(world_parts)
def test_sdf_structured_world_or_error(parts):
    COUNTS["inputs"] += 1
    """SDF-shaped documents loaded through a file, with start and goal given as overrides."""
    text = f"<sdf><world name='w'>{''.join(parts)}</world></sdf>"
    path = os.path.join(TMP, "fuzz.sdf")
    with open(path, "w", encoding="utf-8") as fh:
        fh.write(text)
    world_or_error(load_world_sdf, path, start=(50.0, 50.0, 0.0), goal=(-50.0, -50.0))


@FUZZ
@given(anything | world_dicts)
def test_sdf_sidecar_world_or_error(data):
    COUNTS["inputs"] += 1
    sdf = os.path.join(TMP, "side.sdf")
    with open(sdf, "w") as fh:
        fh.write("<sdf><world name='w'><model name='m'><static>1</static><link name='l'>"
                 "<collision name='c'><pose>3 3 0 0 0 0</pose><geometry><box><size>1 1 1</size>"
                 "</box></geometry></collision></link></model></world></sdf>")
    with open(os.path.join(TMP, "side.yaml"), "w") as fh:
        yaml.safe_dump(data, fh, allow_unicode=True)
    world_or_error(load_world, sdf)
