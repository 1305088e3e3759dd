"""A headless X screen (Debian's Xvfb) whose framebuffer the tests read as pixels, and what they read in it.

Xvfb -fbdir keeps the screen in a memory-mapped XWD file, so a screenshot is a file read: no xwd, no
ImageMagick. Used by the rviz screenshot test (test_rviz_screen.py; one of its screenshots is the README's picture).
"""
from __future__ import annotations

import ctypes
import ctypes.util
import os
import shutil
import struct
import subprocess
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np


def free_display(start: int = 90) -> int:
    for n in range(start, start + 100):
        if not Path(f"/tmp/.X{n}-lock").exists() and not Path(f"/tmp/.X11-unix/X{n}").exists():
            return n
    raise RuntimeError("no free X display number in :90 .. :189")


class Xvfb:
    """``with Xvfb(1280, 800) as screen:`` starts a screen; ``screen.env`` carries its DISPLAY."""

    def __init__(self, width: int, height: int):
        if shutil.which("Xvfb") is None:
            raise RuntimeError("Xvfb not found: install Debian's 'xvfb' (make setup does)")
        self.width, self.height = width, height
        self.display = free_display()
        self.fbdir = Path(tempfile.mkdtemp(prefix="xvfb-"))
        self.proc = None

    def __enter__(self) -> "Xvfb":
        self.proc = subprocess.Popen(
            ["Xvfb", f":{self.display}", "-screen", "0", f"{self.width}x{self.height}x24", "-fbdir", str(self.fbdir),
             "-nolisten", "tcp", "-noreset"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        deadline = time.monotonic() + 10
        while not (self.fbdir / "Xvfb_screen0").exists():
            if self.proc.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError(f"Xvfb :{self.display} did not start (exit {self.proc.poll()})")
            time.sleep(0.1)
        self.env = dict(os.environ, DISPLAY=f":{self.display}")
        self.park_pointer()
        return self

    def park_pointer(self) -> None:
        """Moves the pointer from the screen's centre (where Xvfb puts it, over rviz's 3D view) to its
        bottom-right corner; -noreset keeps it there (a server reset, when the last client leaves, puts
        it back). rviz 1.14.19 (Debian's) can crash picking under the pointer while a map updates
        (ros-visualization/rviz#1792, fixed by #1793 in a later release); no one points at the view here."""
        name = ctypes.util.find_library("X11")
        if name is None:
            raise RuntimeError("libX11 not found (Debian's libx11-6, which Xvfb and rviz need)")
        x11 = ctypes.CDLL(name)
        x11.XOpenDisplay.restype = ctypes.c_void_p
        x11.XOpenDisplay.argtypes = [ctypes.c_char_p]
        x11.XDefaultRootWindow.restype = ctypes.c_ulong
        x11.XDefaultRootWindow.argtypes = [ctypes.c_void_p]
        x11.XWarpPointer.argtypes = [ctypes.c_void_p, ctypes.c_ulong, ctypes.c_ulong, ctypes.c_int, ctypes.c_int,
                                     ctypes.c_uint, ctypes.c_uint, ctypes.c_int, ctypes.c_int]
        x11.XSync.argtypes = [ctypes.c_void_p, ctypes.c_int]
        x11.XCloseDisplay.argtypes = [ctypes.c_void_p]
        dpy = x11.XOpenDisplay(f":{self.display}".encode())
        if not dpy:
            raise RuntimeError(f"cannot open the X display :{self.display} to move its pointer")
        try:
            x11.XWarpPointer(dpy, 0, x11.XDefaultRootWindow(dpy), 0, 0, 0, 0, self.width - 1, self.height - 1)
            x11.XSync(dpy, 0)
        finally:
            x11.XCloseDisplay(dpy)

    def __exit__(self, *exc) -> None:
        if self.proc is not None:
            self.proc.terminate()
            try:
                self.proc.wait(5)
            except subprocess.TimeoutExpired:
                self.proc.kill()
        shutil.rmtree(self.fbdir, ignore_errors=True)

    def screenshot(self) -> np.ndarray:
        return read_xwd(self.fbdir / "Xvfb_screen0")


def read_xwd(path) -> np.ndarray:
    """An XWD file (X Window Dump, 24/32-bit TrueColor, as Xvfb writes it) as an RGB uint8 array."""
    data = Path(path).read_bytes()
    header = struct.unpack(">25I", data[:100])
    header_size, width, height = header[0], header[4], header[5]
    byte_order, bits_per_pixel, bytes_per_line, ncolors = header[7], header[11], header[12], header[19]
    if bits_per_pixel != 32:
        raise ValueError(f"{path}: {bits_per_pixel} bits per pixel, only 32 is read")
    pixels = np.frombuffer(data, np.uint8, count=bytes_per_line * height, offset=header_size + 12 * ncolors)
    pixels = pixels.reshape(height, bytes_per_line)[:, :width * 4].reshape(height, width, 4)
    # LSBFirst: B, G, R, pad in memory; MSBFirst: pad, R, G, B
    return pixels[:, :, [2, 1, 0]].copy() if byte_order == 0 else pixels[:, :, [1, 2, 3]].copy()


@dataclass
class RvizView:
    window: tuple          # (x0, y0, x1, y1) of rviz's window on the screen (non-black)
    render: tuple          # (x0, y0, x1, y1) of the 3D view
    render_fraction: float  # of the window's area
    content_fraction: float  # of the 3D view: pixels that are neither the background nor the grid

    def __str__(self) -> str:
        return (f"window {self.window}, 3D view {self.render} ({self.render_fraction:.0%} of the window), "
                f"content {self.content_fraction:.0%} of the view")


def _longest_run(mask: np.ndarray) -> tuple[int, int]:
    best, run_start = (0, 0), None
    for i, m in enumerate(list(mask) + [False]):
        if m and run_start is None:
            run_start = i
        elif not m and run_start is not None:
            if i - run_start > best[1] - best[0]:
                best = (run_start, i)
            run_start = None
    return best


def rviz_view(img: np.ndarray, background=(48, 48, 48), grid=(160, 160, 164), grid_alpha=0.4) -> RvizView:
    """Where rviz's 3D view is and what it shows, from the pixels alone.

    Qt draws its widgets from a few flat greys (239 and 255 here); the 3D view is where the pixels are
    not those, in most of a column and a row (the longest such run of each). The screen behind the window
    is black. Content is what is in the view other than the empty scene: the background colour and the
    grid lines blended over it (the config's colours) are blank, everything else (map cells, walls,
    scans, the robot) is content."""
    px = img.astype(np.int16)
    lit = np.any(img > 8, axis=2)
    ys, xs = np.nonzero(lit)
    if len(xs) == 0:
        return RvizView((0, 0, 0, 0), (0, 0, 0, 0), 0.0, 0.0)
    window = (int(xs.min()), int(ys.min()), int(xs.max()) + 1, int(ys.max()) + 1)
    win = px[window[1]:window[3], window[0]:window[2]]
    flat = np.all(win == win[:, :, :1], axis=2) & np.isin(win[:, :, 0], (239, 240, 255))
    scene = ~flat
    x0, x1 = _longest_run(scene.mean(axis=0) > 0.6)
    y0, y1 = _longest_run(scene[:, x0:x1].mean(axis=1) > 0.6) if x1 > x0 else (0, 0)
    if x1 <= x0 or y1 <= y0:
        return RvizView(window, (0, 0, 0, 0), 0.0, 0.0)
    render = (window[0] + x0, window[1] + y0, window[0] + x1, window[1] + y1)
    view = win[y0:y1, x0:x1]
    bg = np.array(background, np.int16)
    line = np.round(grid_alpha * np.array(grid) + (1 - grid_alpha) * bg).astype(np.int16)
    blank = (np.all(np.abs(view - bg) <= 6, axis=2) | np.all(np.abs(view - line) <= 6, axis=2))
    area = (x1 - x0) * (y1 - y0)
    win_area = (window[2] - window[0]) * (window[3] - window[1])
    return RvizView(window, render, area / max(1, win_area), float(1.0 - blank.mean()))


def write_png(path, img: np.ndarray) -> None:
    """Atomically (a half-written PNG is never left under the name)."""
    import cv2
    from offload_nav.core.file_io import atomic_write
    ok, buf = cv2.imencode(".png", img[:, :, ::-1])
    if not ok:
        raise RuntimeError(f"could not encode {path}")
    atomic_write(path, lambda fh: fh.write(buf.tobytes()))
