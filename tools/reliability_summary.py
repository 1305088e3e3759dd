#!/usr/bin/env python3
"""Prints the reliability suite's figures from the records its tests wrote (test/support/reliability_log.py).

Usage: reliability_summary.py LOG [OUT]   (OUT: also write the figures there)
Exit 1 when a crash or a lost episode/checkpoint was recorded, 2 when LOG has no records.
"""
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "catkin_ws" / "src" / "offload_nav" / "test"))
from support.reliability_log import FIELDS, LABELS, summary  # noqa: E402


def main(argv) -> int:
    if len(argv) not in (2, 3):
        print(__doc__, file=sys.stderr)
        return 2
    log = Path(argv[1])
    if not log.exists() or not log.read_text().strip():
        print(f"[reliability] no records in {log} (were the reliability tests run?)", file=sys.stderr)
        return 2
    totals, per_test = summary(log)
    width = max(len(t) for t in per_test)
    lines = ["reliability suite: " + ", ".join(f"{k}" for k in FIELDS),
             f"{'test':<{width}}  " + "  ".join(f"{k:>7}" for k in FIELDS)]
    for name in sorted(per_test):
        lines.append(f"{name:<{width}}  " + "  ".join(f"{per_test[name][k]:>7}" for k in FIELDS))
    lines.append("")
    lines += [f"{LABELS[k]}: {totals[k]}" + (" (target 0)" if k in ("crashes", "lost") else "") for k in FIELDS]
    text = "\n".join(lines)
    print(text)
    if len(argv) == 3:
        out = Path(argv[2])
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp = out.with_suffix(".tmp")
        tmp.write_text(text + "\n")
        tmp.replace(out)
    return 1 if totals["crashes"] or totals["lost"] else 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv))
