"""map_server-compatible saving and loading of grids: classes, geometry, orientation, atomicity, errors."""
import os

import numpy as np
import pytest
import yaml

from offload_nav.core import map_io
from offload_nav.core.grid import Grid
from offload_nav.core.map_io import MapFileError, load_map, read_pgm, save_map


@pytest.fixture
def grid():
    # 3 rows (y) x 4 cols (x); row 0 is the bottom (y = origin_y)
    data = np.array([[0, 19, 20, 64],
                     [65, 100, -1, 50],
                     [-1, -1, 100, 0]], dtype=np.int8)
    return Grid(data, 0.05, -1.5, 2.25)


def test_save_writes_map_server_yaml(tmp_path, grid):
    pgm, yml = save_map(grid, tmp_path / "maps" / "fused")     # the directory is created
    assert pgm == tmp_path / "maps" / "fused.pgm" and yml == tmp_path / "maps" / "fused.yaml"
    meta = yaml.safe_load(yml.read_text())
    assert meta == {"image": "fused.pgm", "resolution": 0.05, "origin": [-1.5, 2.25, 0.0], "negate": 0,
                    "occupied_thresh": 0.65, "free_thresh": 0.196, "mode": "trinary"}


def test_pgm_header_classes_and_orientation(tmp_path, grid):
    pgm, _ = save_map(grid, tmp_path / "m")
    raw = pgm.read_bytes()
    header = b"P5\n4 3\n255\n"
    assert raw.startswith(header) and len(raw) == len(header) + 12
    img = np.frombuffer(raw[len(header):], dtype=np.uint8).reshape(3, 4)
    # top image row = max y = grid row 2; occupied (>= 65) 0, free (0..19) 254, else 205
    assert img.tolist() == [[205, 205, 0, 254],
                            [0, 0, 205, 205],
                            [254, 254, 205, 205]]
    assert np.array_equal(read_pgm(pgm), img)


def test_round_trip_trinary_classes_and_geometry(tmp_path, grid):
    _, yml = save_map(grid, tmp_path / "m")
    back = load_map(yml)
    assert (back.resolution, back.origin_x, back.origin_y) == (0.05, -1.5, 2.25)
    assert back.data.dtype == np.int8
    expected = np.array([[0, 0, -1, -1],          # 19 free; 20 and 64 undecided -> unknown
                         [100, 100, -1, -1],
                         [-1, -1, 100, 0]])
    assert back.data.tolist() == expected.tolist()
    # a trinary grid survives a second round trip exactly
    _, yml2 = save_map(back, tmp_path / "again.yaml")
    assert yml2.name == "again.yaml"
    assert np.array_equal(load_map(yml2).data, back.data)


@pytest.mark.parametrize("value,shown", [(0.05, "0.05"), (float(np.float32(0.05)), "0.05"),
                                         (float(np.float32(-12.3)), "-12.3"), (float(np.float32(0.025)), "0.025"),
                                         (1.0 / 3.0, "0.333333333"), (-1.5, "-1.5"), (2.0, "2.0")])
def test_yaml_floats_are_rounded(value, shown):
    assert repr(map_io.yaml_float(value)) == shown


def test_a_float32_grid_is_saved_with_short_numbers_and_loads_the_same(tmp_path):
    # the SLAM core's geometry is float32: 0.05 arrives as 0.05000000074505806
    data = np.array([[0, 100, -1], [100, 0, 0]], dtype=np.int8)
    res, ox, oy = (float(np.float32(v)) for v in (0.05, -12.3, 7.1))
    assert repr(res) == "0.05000000074505806"
    grid = Grid(data, res, ox, oy)
    _, yml = save_map(grid, tmp_path / "slam")
    text = yml.read_text()
    assert "resolution: 0.05\n" in text and "origin: [-12.3, 7.1, 0.0]" in text, text
    back = load_map(yml)
    assert np.array_equal(back.data, grid.data)
    # the same float32 geometry, and within a nanometre as doubles
    for got, saved in zip((back.resolution, back.origin_x, back.origin_y), (res, ox, oy)):
        assert np.float32(got) == np.float32(saved) and abs(got - saved) < 1e-6
    assert np.array_equal(load_map(save_map(back, tmp_path / "again")[1]).data, back.data)
    assert yml.read_text() == (tmp_path / "again.yaml").read_text().replace("again.pgm", "slam.pgm")


def test_load_map_server_variants(tmp_path):
    # a hand-written map_server map: comment in the header, negate 1, scale mode, maxval 255
    img = np.array([[0, 255, 128]], dtype=np.uint8)
    (tmp_path / "v.pgm").write_bytes(b"P5\n# made by hand\n3 1\n255\n" + img.tobytes())
    (tmp_path / "v.yaml").write_text("image: v.pgm\nresolution: 0.1\norigin: [1, 2, 0]\nnegate: 1\n"
                                     "occupied_thresh: 0.65\nfree_thresh: 0.196\nmode: scale\n")
    g = load_map(tmp_path / "v.yaml")
    # negate: occ = color / 255 -> 0 free, 1 occupied, 128/255 = 0.502 -> 1 + 98 * (0.502-0.196)/0.454
    assert g.data.tolist() == [[0, 100, int(1 + 98 * ((128 / 255 - 0.196) / (0.65 - 0.196)))]]
    assert (g.origin_x, g.origin_y) == (1.0, 2.0)


def test_atomic_write_keeps_old_files_on_failure(tmp_path, grid, monkeypatch):
    pgm, yml = save_map(grid, tmp_path / "m")
    old_pgm, old_yaml = pgm.read_bytes(), yml.read_bytes()
    bigger = Grid(np.full((5, 7), 100, dtype=np.int8), 0.1, 0.0, 0.0)

    def failing_replace(src, dst):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(map_io.os, "replace", failing_replace)
    with pytest.raises(OSError):
        save_map(bigger, tmp_path / "m")
    assert pgm.read_bytes() == old_pgm and yml.read_bytes() == old_yaml
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.pgm", "m.yaml"]   # no temp left behind


def test_atomic_write_yaml_replaced_last(tmp_path, grid, monkeypatch):
    real_replace = os.replace
    order = []

    def recording_replace(src, dst):
        # when the YAML is renamed into place, the image it names is already complete
        if str(dst).endswith(".yaml"):
            meta = yaml.safe_load(open(src).read())
            assert read_pgm(tmp_path / meta["image"]).shape == (grid.height, grid.width)
        order.append(os.path.basename(dst))
        real_replace(src, dst)

    monkeypatch.setattr(map_io.os, "replace", recording_replace)
    save_map(grid, tmp_path / "m")
    assert order == ["m.pgm", "m.yaml"]


def test_atomic_write_failure_while_writing_leaves_no_final_file(tmp_path, grid, monkeypatch):
    def failing_fsync(fd):
        raise OSError(5, "I/O error")

    monkeypatch.setattr(map_io.os, "fsync", failing_fsync)
    with pytest.raises(OSError):
        save_map(grid, tmp_path / "new")
    assert list(tmp_path.iterdir()) == []


def write_yaml(tmp_path, **overrides):
    meta = {"image": "m.pgm", "resolution": 0.05, "origin": [0.0, 0.0, 0.0], "negate": 0,
            "occupied_thresh": 0.65, "free_thresh": 0.196, "mode": "trinary"}
    meta.update(overrides)
    meta = {k: v for k, v in meta.items() if v is not None}
    path = tmp_path / "m.yaml"
    path.write_text(yaml.safe_dump(meta))
    return path


@pytest.mark.parametrize("overrides, field", [
    (dict(resolution=None), "resolution"),
    (dict(resolution=-1.0), "resolution"),
    (dict(resolution="fine"), "resolution"),
    (dict(origin=[0.0, 0.0]), "origin"),
    (dict(origin=[0.0, 0.0, 0.5]), "origin"),
    (dict(image=None), "image"),
    (dict(mode="fuzzy"), "mode"),
    (dict(negate=2), "negate"),
    (dict(occupied_thresh=None), "occupied_thresh"),
    (dict(free_thresh=0.9), "free_thresh"),
])
def test_load_errors_name_file_and_field(tmp_path, grid, overrides, field):
    save_map(grid, tmp_path / "m")
    path = write_yaml(tmp_path, **overrides)
    with pytest.raises(MapFileError) as info:
        load_map(path)
    assert field in str(info.value) and str(path) in str(info.value)


def test_load_image_errors_name_the_image(tmp_path, grid):
    path = write_yaml(tmp_path)
    with pytest.raises(MapFileError, match="m.pgm.*cannot read"):
        load_map(path)
    (tmp_path / "m.pgm").write_bytes(b"P2\n2 2\n255\n0 0 0 0\n")
    with pytest.raises(MapFileError, match="magic"):
        load_map(path)
    (tmp_path / "m.pgm").write_bytes(b"P5\n2 2\n255\n\x00\x00\x00")
    with pytest.raises(MapFileError, match="data"):
        load_map(path)
    (tmp_path / "m.pgm").write_bytes(b"P5\n2 2\n65535\n" + bytes(8))
    with pytest.raises(MapFileError, match="maxval"):
        load_map(path)
    (tmp_path / "m.yaml").write_text("image: [unclosed\n")
    with pytest.raises(MapFileError, match="m.yaml.*YAML"):
        load_map(path)
    with pytest.raises(MapFileError, match="missing.yaml"):
        load_map(tmp_path / "missing.yaml")


def test_save_rejects_empty_grid(tmp_path):
    with pytest.raises(ValueError, match="no cells"):
        save_map(Grid(np.zeros((0, 3), dtype=np.int8), 0.05), tmp_path / "e")


def test_atomic_writes_get_the_mode_of_a_plain_open(tmp_path):
    """mkstemp's 0600 would leave policies and maps unreadable to other users and the install space."""
    from offload_nav.core.file_io import current_umask, write_text_atomic
    mask = os.umask(0o027)
    try:
        assert current_umask() == 0o027
        path = write_text_atomic(tmp_path / "x.txt", "x")
        assert path.stat().st_mode & 0o777 == 0o640
    finally:
        os.umask(mask)

