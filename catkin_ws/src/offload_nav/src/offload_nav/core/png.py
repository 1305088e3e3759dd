"""PNG files from numpy images with the standard library only (zlib, struct): no OpenCV or matplotlib for
a map picture. 8-bit greyscale ``(H, W)`` or RGB ``(H, W, 3)``, row 0 at the top."""
from __future__ import annotations

import os
import struct
import zlib

import numpy as np

from offload_nav.core.file_io import write_bytes_atomic

SIGNATURE = b"\x89PNG\r\n\x1a\n"
GREY, RGB = 0, 2        # PNG colour types


def _chunk(kind: bytes, body: bytes) -> bytes:
    return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body) & 0xFFFFFFFF)


def encode_png(img: np.ndarray) -> bytes:
    """The PNG bytes of a uint8 image, (H, W) grey or (H, W, 3) RGB."""
    img = np.asarray(img)
    if img.dtype != np.uint8:
        raise ValueError(f"encode_png: the image must be uint8, got {img.dtype}")
    if img.ndim == 2:
        colour = GREY
    elif img.ndim == 3 and img.shape[2] == 3:
        colour = RGB
    else:
        raise ValueError(f"encode_png: expected (H, W) or (H, W, 3), got shape {img.shape}")
    h, w = img.shape[:2]
    if h == 0 or w == 0:
        raise ValueError(f"encode_png: the image is empty ({h} x {w})")
    rows = np.ascontiguousarray(img).reshape(h, -1)
    raw = np.hstack([np.zeros((h, 1), dtype=np.uint8), rows]).tobytes()   # filter type 0 on every row
    header = struct.pack(">IIBBBBB", w, h, 8, colour, 0, 0, 0)
    return SIGNATURE + _chunk(b"IHDR", header) + _chunk(b"IDAT", zlib.compress(raw, 6)) + _chunk(b"IEND", b"")


def decode_png(data: bytes) -> np.ndarray:
    """The image of a PNG as :func:`encode_png` writes it: 8-bit grey or RGB, not interlaced, rows
    unfiltered (a reader for the tests and for checking a written map, not for any PNG)."""
    if not data.startswith(SIGNATURE):
        raise ValueError("decode_png: not a PNG (bad signature)")
    pos, idat, header = len(SIGNATURE), b"", None
    while pos + 8 <= len(data):
        n, kind = struct.unpack(">I4s", data[pos:pos + 8])
        body = data[pos + 8:pos + 8 + n]
        pos += 12 + n
        if kind == b"IHDR":
            header = struct.unpack(">IIBBBBB", body)
        elif kind == b"IDAT":
            idat += body
        elif kind == b"IEND":
            break
    if header is None:
        raise ValueError("decode_png: no IHDR chunk")
    w, h, depth, colour, _, _, interlace = header
    if depth != 8 or colour not in (GREY, RGB) or interlace:
        raise ValueError(f"decode_png: only 8-bit grey/RGB non-interlaced, got depth {depth} colour {colour}")
    channels = 3 if colour == RGB else 1
    raw = np.frombuffer(zlib.decompress(idat), dtype=np.uint8).reshape(h, 1 + w * channels)
    if raw[:, 0].any():
        raise ValueError("decode_png: filtered rows are not supported")
    img = raw[:, 1:].reshape(h, w, channels)
    return img[:, :, 0].copy() if channels == 1 else img.copy()


def write_png(path: str | os.PathLike, img: np.ndarray):
    """Writes ``img`` as a PNG atomically (see :func:`offload_nav.core.file_io.atomic_write`)."""
    return write_bytes_atomic(path, encode_png(img))
