"""The world generator (offload_nav.world.generate) and its CLI: every family x several seeds loads
back as the same world, has a padded path, runs in the env and in the simulator's lidar, and is the
same world every time; bad parameters are refused naming them."""
import dataclasses
import math

import pytest

from offload_nav.cli import worldgen as cli
from offload_nav.core.params import ConfigError
from offload_nav.core.png import decode_png
from offload_nav.world import load_world
from offload_nav.world.generate import FAMILIES, generate, generated, padded_path, write_world
from offload_nav.world.model import WorldError, footprint_contains
from support.lidar_raster import check_against_lidar

SEEDS = (0, 1, 2, 3)


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    """Every family x SEEDS, written once: (Generated, path)."""
    out = tmp_path_factory.mktemp("worlds")
    return {(f, s): (g, write_world(out / f"{f}_{s}.yaml", g))
            for f in FAMILIES for s in SEEDS for g in [generated(f, s)]}


@pytest.mark.parametrize("family", sorted(FAMILIES))
def test_every_seed_loads_back_as_the_same_world_with_a_padded_path(family, written):
    for seed in SEEDS:
        g, path = written[(family, seed)]
        loaded = load_world(path)
        assert loaded == dataclasses.replace(g.world, source=path)
        for x, y in (loaded.start[:2], loaded.goal):
            assert not any(footprint_contains(o, x, y) for o in loaded.obstacles)
        plan = padded_path(loaded, g.params["clearance"])
        assert plan.ok, plan.reason
        assert plan.length >= math.dist(loaded.start[:2], loaded.goal) - 1e-6
        assert g.path_length == pytest.approx(plan.length, abs=0.01)
    # seeds give different worlds
    assert len({written[(family, s)][0].world.obstacles for s in SEEDS}) == len(SEEDS)


@pytest.mark.parametrize("family", sorted(FAMILIES))
def test_the_same_family_seed_and_params_give_the_same_world(family, tmp_path):
    a, b = generated(family, 5), generated(family, 5)
    assert a.spec == b.spec and a.world == b.world
    assert write_world(tmp_path / "a.yaml", a) and (tmp_path / "a.yaml").read_bytes() == \
        (write_world(tmp_path / "b.yaml", b) and (tmp_path / "b.yaml").read_bytes())
    assert generate(family, 5) == a.world
    other = generated(family, 5, clearance=0.3)              # another parameter: recorded with the world
    assert other.params["clearance"] == 0.3 and a.params["clearance"] != 0.3


def test_the_path_check_rejects_what_the_padded_footprint_cannot_pass():
    # aisles narrower than twice the clearance: no layout passes, and the error says why
    with pytest.raises(WorldError, match=r"shelf_aisles seed 0: no layout .* 1\.3 m clearance in 3 attempts"):
        generated("shelf_aisles", 0, clearance=1.3, max_attempts=3, lane_width=4.0)
    g = generated("room_grid", 0)
    assert not padded_path(g.world, clearance=0.8).ok          # the 1.4 m doors are too narrow for it


def test_dead_end_edge_puts_the_corridors_end_beyond_the_network():
    for seed in SEEDS:
        g = generated("dead_end_edge", seed, beyond=1.5)
        net, walls = g.world.network, g.spec["walls"]
        back = walls[2]                                         # the enclosure's west wall
        mouth = walls[0][0]
        ax, ay = net.access_point
        assert net.range == pytest.approx(back[0] - 0.05 - ax - 1.5, abs=2e-3)
        assert net.distance(back[0] - 0.05, ay) > net.range     # the back wall: outside
        assert net.distance(mouth, ay) < net.range - 1.0        # the corridor's mouth: inside
        assert net.distance(*g.world.goal) > net.range


def test_room_grid_walls_up_only_doors_the_rooms_do_not_need():
    def open_doors(g, rows=3, cols=3):
        doors = rows * (cols - 1) + (rows - 1) * cols
        return len(g.spec["walls"]) - doors                      # an open door splits its wall in two
    assert open_doors(generated("room_grid", 1, walled_fraction=1.0, furniture=0)) == 3 * 3 - 1   # a tree
    assert open_doors(generated("room_grid", 1, walled_fraction=0.0, furniture=0)) == 12         # all
    assert open_doors(generated("room_grid", 2, rows=2, cols=4, walled_fraction=1.0), 2, 4) == 7


def test_shelf_aisles_closes_the_given_share_of_aisles_and_leaves_one_open():
    g = generated("shelf_aisles", 3, aisles=4, closed_fraction=0.5)
    assert len(g.spec["boxes"]) == 5 + 2                          # 5 shelf rows, 2 pallets
    g = generated("shelf_aisles", 3, aisles=3, closed_fraction=1.0)
    assert len(g.spec["boxes"]) == 4 + 2                          # all but one closed


def test_clutter_density_sets_how_much_is_covered():
    def covered(g):
        return sum(math.pi * r * r for _, _, r in g.spec.get("cylinders", [])) + \
            sum(sx * sy for _, _, sx, sy, _ in g.spec.get("boxes", []))
    assert "cylinders" not in generated("clutter", 0, density=0.0).spec
    low, high = covered(generated("clutter", 0, density=0.05)), covered(generated("clutter", 0, density=0.25))
    band = (14.0 - 5.0) * 8.0
    assert low == pytest.approx(0.05 * band, rel=0.3) and high == pytest.approx(0.25 * band, rel=0.2)


@pytest.mark.parametrize("family,params,message", [
    ("mazes", {}, "unknown family 'mazes'; known: shelf_aisles"),
    ("clutter", {"densty": 0.1}, "unknown parameter.*densty"),
    ("clutter", {"density": 0.9}, "parameter 'density' = 0.9: must be <= 0.35"),
    ("clutter", {"min_size": 0.5, "max_size": 0.2}, "'min_size' = 0.5 exceeds max_size"),
    ("room_grid", {"rows": "3"}, "parameter 'rows' = '3': expected an integer"),
    ("dead_end_edge", {"beyond": 6.5, "corridor_length": 7.0}, "'beyond' = 6.5 must be below corridor_length - 1"),
])
def test_bad_parameters_are_refused_naming_them(family, params, message):
    with pytest.raises(ConfigError, match=message):
        generated(family, 0, **params)


@pytest.mark.parametrize("seed", [-1, 1.5, True])
def test_a_bad_seed_is_refused(seed):
    with pytest.raises(ConfigError, match="seed must be an integer >= 0"):
        generated("clutter", seed)


@pytest.mark.parametrize("family", sorted(FAMILIES))
def test_the_true_grid_of_a_generated_world_holds_what_the_lidar_sees(family, written):
    assert check_against_lidar(written[(family, 0)][0].world, poses=8) >= 0.9


def test_the_env_resets_and_steps_on_generated_worlds_given_as_paths(written):
    from offload_nav.offload.env import EnvConfig, OffloadNavEnv
    paths = [str(written[(f, 1)][1]) for f in sorted(FAMILIES)]
    env = OffloadNavEnv(EnvConfig(worlds=paths, max_episode_time=5.0))
    try:
        for i, path in enumerate(paths):
            obs, info = env.reset(seed=3, options={"world_index": i})
            assert env.observation_space.contains(obs)
            world = load_world(path)
            assert env.start[:2] == pytest.approx(world.start[:2]) and env.goal_world == pytest.approx(world.goal)
            env.step(0)
    finally:
        env.close()


def test_the_cli_writes_the_worlds_and_previews_it_says(tmp_path, capsys):
    assert cli.main(["room_grid", "--seed", "4", "--count", "2", "--out", str(tmp_path), "--png",
                     "--furniture", "0", "--door-width", "1.6"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert len(out) == 2 and all(line.startswith("wrote ") for line in out)
    for seed in (4, 5):
        path = tmp_path / f"room_grid_{seed}.yaml"
        assert str(path) in out[seed - 4]
        g = generated("room_grid", seed, furniture=0, door_width=1.6)
        assert load_world(path) == dataclasses.replace(g.world, source=str(path))
        assert "door_width: 1.6" in path.read_text() and "furniture: 0" in path.read_text()
        img = decode_png((tmp_path / f"room_grid_{seed}.png").read_bytes())
        assert img.ndim == 3 and ((img == (0, 170, 0)).all(axis=2)).any() and ((img == (220, 0, 0)).all(axis=2)).any()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["room_grid_4.png", "room_grid_4.yaml",
                                                          "room_grid_5.png", "room_grid_5.yaml"]


def test_the_cli_reports_bad_parameters_and_writes_nothing(tmp_path, capsys):
    assert cli.main(["clutter", "--seed", "0", "--out", str(tmp_path), "--density", "0.5"]) == 1
    assert "worldgen: error: worldgen clutter: parameter 'density' = 0.5: must be <= 0.35" in capsys.readouterr().err
    assert cli.main(["clutter", "--seed", "-2", "--out", str(tmp_path)]) == 2
    assert not list(tmp_path.iterdir())


def test_the_heuristic_reaches_the_goal_on_a_generated_world_of_each_family(written):
    from offload_nav.core.episode import run_episode
    from offload_nav.offload.baselines import make_policy
    from offload_nav.offload.env import EnvConfig, OffloadNavEnv
    paths = [str(written[(f, 0)][1]) for f in sorted(FAMILIES)]
    env = OffloadNavEnv(EnvConfig(worlds=paths))
    try:
        for i, path in enumerate(paths):
            s = run_episode(env, make_policy("heuristic"), seed=1, options={"world_index": i}).summary
            assert s["success"] and s["collisions"] == 0, (path, s)
            assert s["path_length"] >= math.dist(env.start[:2], env.goal_world) - 1.0
    finally:
        env.close()
