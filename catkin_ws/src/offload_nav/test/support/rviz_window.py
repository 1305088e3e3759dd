"""The `QMainWindow State` of a .rviz file: Qt's QMainWindow::saveState() bytes, hex-encoded.

rviz restores its dock layout from it. Without it Qt sizes the docks from their size hints, and the Displays
tree (long display names) takes most of the window: the 3D view ends up a strip at the edge. The shipped
configs carry a state made here:

    python3 test/support/rviz_window.py                  # prints the hex for the shipped layout
    python3 test/support/rviz_window.py rviz/*.rviz      # writes it into the configs' Window Geometry

The format (Qt 5, qdockarealayout.cpp): int 0xff (version marker), int 0 (version), uchar 0xfd (dock
areas), int n, then per area int area (0 left, 1 right, 2 top, 3 bottom), QSize, uchar 0xfc (sequence),
uchar orientation (1 horizontal, 2 vertical), int n, and per dock uchar 0xfb, QString objectName (rviz
names the dock after the panel), uchar flags (1 visible), int pos, int size, int min, int max; then the
central widget's QSize and the four corners. Then the toolbar section: rviz's one bar, 'Tools', at the top.
"""
from __future__ import annotations

import struct
from dataclasses import dataclass

AREAS = {"left": 0, "right": 1, "top": 2, "bottom": 3}
ORIENTATION = {"left": 2, "right": 2, "top": 1, "bottom": 1}   # docks stack vertically at the sides


@dataclass(frozen=True)
class Dock:
    name: str          # the panel's Name in the config (rviz's dock objectName)
    area: str          # left, right, top or bottom
    size: int          # px across the area (width at the sides, height at top and bottom)
    visible: bool = True


def _qstring(text: str) -> bytes:
    raw = text.encode("utf-16-be")
    return struct.pack(">I", len(raw)) + raw


def encode(width: int, height: int, docks: list[Dock]) -> str:
    by_area: dict[str, list[Dock]] = {}
    for d in docks:
        by_area.setdefault(d.area, []).append(d)
    out = struct.pack(">ii", 0xFF, 0) + b"\xfd" + struct.pack(">i", len(by_area))
    central_w, central_h = width, height
    for area in sorted(by_area, key=AREAS.get):
        items = by_area[area]
        across = max(d.size for d in items)
        side = area in ("left", "right")
        area_size = (across, height) if side else (width, across)
        if any(d.visible for d in items):
            if side:
                central_w -= across
            else:
                central_h -= across
        out += struct.pack(">iii", AREAS[area], *area_size) + b"\xfc" + bytes([ORIENTATION[area]])
        out += struct.pack(">i", len(items))
        along = (height if side else width) // len(items)
        for i, d in enumerate(items):
            out += b"\xfb" + _qstring(d.name) + bytes([1 if d.visible else 0])
            out += struct.pack(">iiii", i * along, along, 0, 0xFFFFFF)
    out += struct.pack(">ii", max(1, central_w), max(1, central_h))
    out += struct.pack(">iiii", 4, 4, 8, 8)            # corners: top, top, bottom, bottom (Qt's default)
    # toolbars (qtoolbararealayout.cpp): uchar 0xfc, int lines; per line int area (2 top), int n; per bar
    # QString name, uchar visible, int pos, int size (-1: its own), two packed geometry ints (0: docked).
    # Without this section Qt puts rviz's "Tools" bar over the menu bar.
    out += b"\xfc" + struct.pack(">iii", 1, 2, 1) + _qstring("Tools") + b"\x01" + struct.pack(">iiII", 0, -1, 0, 0)
    return out.hex()


def decode(hex_state: str) -> dict:
    """Area and visibility of each dock, and the area sizes: {name: (area, visible, area_size)}."""
    data = bytes.fromhex(hex_state)
    pos = 0

    def take(fmt):
        nonlocal pos
        values = struct.unpack_from(fmt, data, pos)
        pos += struct.calcsize(fmt)
        return values

    marker, _version = take(">ii")
    assert marker == 0xFF, f"not a QMainWindow state (marker {marker:#x})"
    (tag,) = take(">B")
    assert tag == 0xFD, f"no dock-area section (tag {tag:#x})"
    (n_areas,) = take(">i")
    names = {v: k for k, v in AREAS.items()}
    docks = {}
    for _ in range(n_areas):
        area, w, h = take(">iii")
        seq, _orient = take(">BB")
        assert seq == 0xFC, "nested or tabbed dock areas are not used here"
        (n,) = take(">i")
        for _ in range(n):
            (wm,) = take(">B")
            assert wm == 0xFB
            (length,) = take(">I")
            name = data[pos:pos + length].decode("utf-16-be")
            pos += length
            (flags,) = take(">B")
            take(">iiii")
            docks[name] = (names[area], bool(flags & 1), (w, h))
    return docks


# The shipped layout: a narrow Displays panel on the left (Qt keeps it at least as wide as its four
# buttons, ~340 px); Views (right) and Time (bottom) hidden, Panels > Views / Time shows them; the 3D view
# gets the rest. The window fits a 1280x800 screen.
WINDOW = (1200, 740)
SHIPPED = [Dock("Displays", "left", 260), Dock("Views", "right", 260, visible=False), Dock("Time", "bottom", 60, visible=False)]



def window_geometry(width: int = WINDOW[0], height: int = WINDOW[1], docks: list[Dock] = SHIPPED) -> str:
    """The Window Geometry section of a .rviz file (its last section) for this layout."""
    lines = ["Window Geometry:"]
    for d in sorted(docks, key=lambda d: d.name):
        lines += [f"  {d.name}:", "    collapsed: false"]
    lines += [f"  Height: {height}", "  Hide Left Dock: false",
              f"  Hide Right Dock: {'false' if any(d.visible for d in docks if d.area == 'right') else 'true'}",
              f"  QMainWindow State: {encode(width, height, docks)}", f"  Width: {width}", "  X: 0", "  Y: 0"]
    return "\n".join(lines) + "\n"


def write_into(path: str, width: int = WINDOW[0], height: int = WINDOW[1]) -> None:
    from pathlib import Path
    text = Path(path).read_text()
    head, sep, _ = text.partition("\nWindow Geometry:")
    if not sep:
        raise SystemExit(f"{path}: no 'Window Geometry:' section to replace")
    Path(path).write_text(head + "\n" + window_geometry(width, height))


if __name__ == "__main__":
    import sys
    if len(sys.argv) > 1:
        for p in sys.argv[1:]:
            write_into(p)
    else:
        print(encode(*WINDOW, SHIPPED))
