"""The wire format of an offloaded scan: what the link carries, so a shorter scan costs fewer bytes.

A LaserScan clipped to a short range still has one float per beam, most of them +inf. The link
carries it compactly instead (lossless to ``quantum``):

- a 12-byte header: beam count (uint32), range_max and the quantum (float32);
- 2 bits per beam: +inf (no return within range_max), a return, NaN (erroneous), -inf (too close);
- a uint16 per return: the range in quanta (1 mm, or range_max / 65535 beyond 65 m).

A reading at or beyond range_max is no return (+inf), as :func:`offload_nav.core.scan.clip_ranges`
makes it. The size of a scan message on the link is :data:`LASER_SCAN_OVERHEAD` (its header, frame and
angles) plus :func:`encoded_size`; the training env and the ``cloud_link`` node both use
:func:`scan_message_bytes`.
"""
from __future__ import annotations

import struct

import numpy as np

LASER_SCAN_OVERHEAD = 70        # bytes of a LaserScan besides its ranges: header, frame id, angles, times
HEADER = struct.Struct("<Iff")
_INF, _RETURN, _NAN, _NEG = 0, 1, 2, 3


def quantum(range_max: float) -> float:
    return max(0.001, float(range_max) / 65535.0)


def _classes(ranges: np.ndarray, range_max: float) -> np.ndarray:
    r = np.asarray(ranges, dtype=np.float64)
    cls = np.full(r.shape, _INF, dtype=np.uint8)
    with np.errstate(invalid="ignore"):
        cls[np.isfinite(r) & (r < range_max)] = _RETURN
    cls[np.isnan(r)] = _NAN
    cls[np.isneginf(r)] = _NEG
    return cls


def encoded_size(ranges, range_max: float) -> int:
    """Bytes of :func:`encode` (without encoding): the returns are _classes' (finite, below range_max),
    counted without building the classes (the env sizes every offloaded scan)."""
    r = np.asarray(ranges, dtype=np.float64)
    with np.errstate(invalid="ignore"):
        returns = int(np.count_nonzero((r < range_max) & (r != -np.inf)))    # NaN and +inf fail the first
    return HEADER.size + (r.size + 3) // 4 + 2 * returns


def scan_message_bytes(ranges, range_max: float) -> int:
    """A scan message's size on the link."""
    return LASER_SCAN_OVERHEAD + encoded_size(ranges, range_max)


def encode(ranges, range_max: float) -> bytes:
    cls = _classes(ranges, range_max)
    q = quantum(range_max)
    r = np.asarray(ranges, dtype=np.float64)
    padded = np.zeros(((cls.size + 3) // 4) * 4, dtype=np.uint8)
    padded[:cls.size] = cls
    packed = (padded[0::4] | (padded[1::4] << 2) | (padded[2::4] << 4) | (padded[3::4] << 6)).astype(np.uint8)
    values = np.clip(np.rint(r[cls == _RETURN] / q), 0, 65535).astype("<u2")
    return HEADER.pack(cls.size, float(range_max), q) + packed.tobytes() + values.tobytes()


def decode(data: bytes) -> tuple[np.ndarray, float]:
    """(ranges as float32, range_max) of :func:`encode`'s bytes."""
    if len(data) < HEADER.size:
        raise ValueError(f"scan codec: {len(data)} bytes, shorter than the {HEADER.size}-byte header")
    n, range_max, q = HEADER.unpack_from(data)
    n_packed = (n + 3) // 4
    packed = np.frombuffer(data, dtype=np.uint8, count=n_packed, offset=HEADER.size)
    cls = np.stack([(packed >> s) & 3 for s in (0, 2, 4, 6)], axis=1).reshape(-1)[:n]
    returns = int(np.count_nonzero(cls == _RETURN))
    if len(data) != HEADER.size + n_packed + 2 * returns:
        raise ValueError(f"scan codec: {len(data)} bytes, expected {HEADER.size + n_packed + 2 * returns} "
                         f"for {n} beams with {returns} returns")
    values = np.frombuffer(data, dtype="<u2", count=returns, offset=HEADER.size + n_packed)
    out = np.full(n, np.inf, dtype=np.float32)
    out[cls == _RETURN] = values.astype(np.float64) * q
    out[cls == _NAN] = np.nan
    out[cls == _NEG] = -np.inf
    return out, float(range_max)
