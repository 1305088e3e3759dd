"""Saving and loading grids as map_server maps: a binary PGM image plus its YAML description.

:func:`save_map` writes what ``map_saver`` writes: a trinary P5 PGM (occupied, value >= 65 -> 0 black;
free, 0 <= value <= 19.6 -> 254; anything else, unknown or undecided -> 205) whose top image row is the
grid's top (max y) row, and a YAML with ``image`` (the PGM's basename), ``resolution``,
``origin [x, y, 0.0]``, ``negate 0``, ``occupied_thresh 0.65``, ``free_thresh 0.196``, ``mode trinary``.

Both files are written atomically: each goes to a temporary file in the target directory, is fsynced,
and is then renamed over the final name with :func:`os.replace`; the PGM is renamed first and the YAML
last, so a reader that sees the (new) YAML finds its image. A failure before the renames leaves the old
files untouched and no temporary file behind.

:func:`load_map` reads such a pair back (any map_server map with a P5 PGM, axis-aligned origin, modes
trinary / scale / raw) with map_server's thresholding rules.
"""
from __future__ import annotations

import math
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from offload_nav.core.grid import Grid

OCCUPIED_THRESH = 0.65
FREE_THRESH = 0.196
PIXEL_OCCUPIED, PIXEL_FREE, PIXEL_UNKNOWN = 0, 254, 205
MODES = ("trinary", "scale", "raw")


class MapFileError(ValueError):
    """A map YAML or its image is missing, malformed or unsupported; the message names file and field."""


# --- saving --------------------------------------------------------------------------------------------
def to_pgm_pixels(grid: Grid) -> np.ndarray:
    """The trinary uint8 image of ``grid``, top row = max y (map_saver's classes and orientation)."""
    d = grid.data.astype(np.int16)
    img = np.full(d.shape, PIXEL_UNKNOWN, dtype=np.uint8)
    img[(d >= 0) & (d <= 100.0 * FREE_THRESH)] = PIXEL_FREE
    img[d >= 100.0 * OCCUPIED_THRESH] = PIXEL_OCCUPIED
    return img[::-1]


def _stem(path_stem: str | os.PathLike) -> Path:
    p = Path(os.fspath(path_stem))
    return p.with_suffix("") if p.suffix in (".yaml", ".yml", ".pgm") else p


def _write_temp(final: Path, payload: bytes) -> str:
    fd, tmp = tempfile.mkstemp(dir=str(final.parent), prefix=f".{final.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(payload)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o644)  # mkstemp makes 0600; a map is meant to be read by others
    except BaseException:
        _unlink(tmp)
        raise
    return tmp


def _unlink(path: str) -> None:
    try:
        os.unlink(path)
    except FileNotFoundError:
        pass


def _fsync_dir(directory: Path) -> None:
    try:
        fd = os.open(str(directory), os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def yaml_float(x: float) -> float:
    """``x`` as the YAML should show it: a value that is exactly a float32 (the SLAM core's resolution
    and origin) as the shortest decimal giving that float32 back (0.05, not 0.05000000074505806), any
    other rounded to 1e-9 (a nanometre, for metres)."""
    x = float(x)
    if not math.isfinite(x):
        return x
    single = np.float32(x)
    if float(single) == x:
        return float(str(single))       # numpy prints a float32 as its shortest round-tripping decimal
    return round(x, 9)


def save_map(grid: Grid, path_stem: str | os.PathLike) -> tuple[Path, Path]:
    """Writes ``<path_stem>.pgm`` and ``<path_stem>.yaml`` atomically; returns their paths.

    Missing directories are created. A ``.yaml``/``.pgm`` suffix on ``path_stem`` is dropped."""
    if grid.size == 0:
        raise ValueError("save_map: the grid has no cells; a PGM map needs at least one")
    stem = _stem(path_stem)
    pgm_path, yaml_path = stem.with_name(stem.name + ".pgm"), stem.with_name(stem.name + ".yaml")
    stem.parent.mkdir(parents=True, exist_ok=True)

    img = to_pgm_pixels(grid)
    pgm = b"P5\n%d %d\n255\n" % (grid.width, grid.height) + np.ascontiguousarray(img).tobytes()
    meta = {"image": pgm_path.name, "resolution": yaml_float(grid.resolution),
            "origin": [yaml_float(grid.origin_x), yaml_float(grid.origin_y), 0.0], "negate": 0,
            "occupied_thresh": OCCUPIED_THRESH, "free_thresh": FREE_THRESH, "mode": "trinary"}
    text = yaml.safe_dump(meta, default_flow_style=None, sort_keys=False)

    temps = []
    try:
        temps.append(_write_temp(pgm_path, pgm))
        temps.append(_write_temp(yaml_path, text.encode("utf-8")))
        os.replace(temps[0], pgm_path)
        os.replace(temps[1], yaml_path)  # last: a reader seeing this YAML finds its image
    finally:
        for t in temps:
            _unlink(t)
    _fsync_dir(stem.parent)
    return pgm_path, yaml_path


# --- loading -------------------------------------------------------------------------------------------
def _number(meta: dict, key: str, where: str, default: Any = None) -> float:
    if key not in meta:
        if default is not None:
            return default
        raise MapFileError(f"{where}: field '{key}' is missing")
    v = meta[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise MapFileError(f"{where}: field '{key}' = {v!r}: expected a finite number")
    return float(v)


def read_pgm(path: Path) -> np.ndarray:
    """A binary (P5) 8-bit PGM as a uint8 ``(rows, cols)`` array, top image row first."""
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise MapFileError(f"{path}: cannot read the image: {exc.strerror}") from exc
    tokens, pos = [], 0
    while len(tokens) < 4:
        while pos < len(raw) and raw[pos:pos + 1].isspace():
            pos += 1
        if pos < len(raw) and raw[pos:pos + 1] == b"#":
            while pos < len(raw) and raw[pos:pos + 1] not in (b"\n", b"\r"):
                pos += 1
            continue
        start = pos
        while pos < len(raw) and not raw[pos:pos + 1].isspace() and raw[pos:pos + 1] != b"#":
            pos += 1
        if start == pos:
            raise MapFileError(f"{path}: PGM header: truncated after {len(tokens)} of 4 fields "
                               "(magic, width, height, maxval)")
        tokens.append(raw[start:pos])
    if tokens[0] != b"P5":
        raise MapFileError(f"{path}: PGM header field 'magic' = {tokens[0][:8]!r}: only binary PGM (P5) "
                           "is supported")
    names = ("width", "height", "maxval")
    values = []
    for name, tok in zip(names, tokens[1:]):
        if not tok.isdigit():
            raise MapFileError(f"{path}: PGM header field '{name}' = {tok[:16]!r}: expected an integer")
        values.append(int(tok))
    width, height, maxval = values
    if width <= 0 or height <= 0:
        raise MapFileError(f"{path}: PGM header fields 'width'/'height' = {width}/{height}: must be > 0")
    if not 0 < maxval <= 255:
        raise MapFileError(f"{path}: PGM header field 'maxval' = {maxval}: only 8-bit images (1..255)")
    pos += 1  # the single whitespace after maxval
    body = raw[pos:pos + width * height]
    if len(body) < width * height:
        raise MapFileError(f"{path}: PGM field 'data': {len(body)} bytes, need width * height = "
                           f"{width * height}")
    img = np.frombuffer(body, dtype=np.uint8).reshape(height, width)
    if maxval != 255:
        img = np.rint(img.astype(np.float64) * (255.0 / maxval)).astype(np.uint8)
    return img


def load_map(yaml_path: str | os.PathLike) -> Grid:
    """The grid of a map_server map (YAML + PGM), with map_server's thresholds; errors name file and field."""
    path = Path(os.fspath(yaml_path))
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise MapFileError(f"{path}: cannot read: {exc.strerror}") from exc
    try:
        meta = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise MapFileError(f"{path}: not valid YAML: {exc}") from exc
    if not isinstance(meta, dict):
        raise MapFileError(f"{path}: expected a mapping with fields image, resolution, origin, ...")

    image = meta.get("image")
    if not isinstance(image, str) or not image:
        raise MapFileError(f"{path}: field 'image' = {image!r}: expected an image file name")
    resolution = _number(meta, "resolution", str(path))
    if resolution <= 0.0:
        raise MapFileError(f"{path}: field 'resolution' = {resolution}: must be > 0")
    origin = meta.get("origin")
    if (not isinstance(origin, (list, tuple)) or len(origin) != 3
            or any(isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v)
                   for v in origin)):
        raise MapFileError(f"{path}: field 'origin' = {origin!r}: expected [x, y, yaw] (finite numbers)")
    if abs(float(origin[2])) > 1e-9:
        raise MapFileError(f"{path}: field 'origin' yaw = {origin[2]}: rotated maps are not supported")
    negate = meta.get("negate", 0)
    if negate not in (0, 1) or isinstance(negate, float):
        raise MapFileError(f"{path}: field 'negate' = {negate!r}: expected 0 or 1")
    occ_th = _number(meta, "occupied_thresh", str(path))
    free_th = _number(meta, "free_thresh", str(path))
    if not 0.0 <= free_th < occ_th <= 1.0:
        raise MapFileError(f"{path}: fields 'free_thresh' / 'occupied_thresh' = {free_th} / {occ_th}: "
                           "need 0 <= free_thresh < occupied_thresh <= 1")
    mode = meta.get("mode", "trinary")
    if mode not in MODES:
        raise MapFileError(f"{path}: field 'mode' = {mode!r}: must be one of {list(MODES)}")

    image_path = Path(image) if os.path.isabs(image) else path.parent / image
    color = read_pgm(image_path).astype(np.int16)
    if negate:
        color = 255 - color
    if mode == "raw":
        data = color.astype(np.uint8).view(np.int8)
    else:
        occ = (255.0 - color) / 255.0
        data = np.full(color.shape, -1, dtype=np.int8)
        if mode == "scale":
            ratio = np.clip((occ - free_th) / (occ_th - free_th), 0.0, 1.0)
            data = (1 + 98 * ratio).astype(np.int8)  # map_server: value = 1 + 98 * ratio
        data[occ > occ_th] = 100
        data[occ < free_th] = 0
    try:
        return Grid(np.ascontiguousarray(data[::-1]), resolution, float(origin[0]), float(origin[1]))
    except ValueError as exc:
        raise MapFileError(f"{image_path}: (mode {mode}) {exc}") from exc
