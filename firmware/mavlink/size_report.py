#!/usr/bin/env python3
"""Flash and RAM of the MAVLink board images by part, from the GNU ld map files
(build/<target>/mavlink_board.map). Standard library only.

usage: size_report.py MAP [MAP ...]   (a table per image, then one JSON line)"""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

PARTS = [  # (name, pattern on the input file) - first match wins
    ("core (AFSMC)", r"/core/"),
    ("board layer", r"/board/"),
    ("MAVLink adapter (mav_board.c)", r"/mavlink/mav_board\.o"),
    ("MAVLink link + generated library (mav_link.c)", r"/mavlink/mav_link\.o"),
    ("float-free f32 conversions", r"/mavlink/f32_fixed\.o"),
    ("self-test driver + ground-station side", r"/mavlink/mcu_selftest\.o"),
    ("startup, semihosting", r"/mcu/"),
    ("libgcc integer helpers", r"libgcc\.a"),
]
FLASH = re.compile(r"^\.(text|rodata|ARM\.exidx|data|vectors)")
RAM = re.compile(r"^\.(data|bss|stack)|^COMMON")
LINE = re.compile(r"^\s(\S+)?\s+0x([0-9a-f]+)\s+0x([0-9a-f]+)\s+(\S+\.(?:o|a\(\S+\)|a))$")


def parse(path: Path) -> dict[str, dict[str, int]]:
    text = path.read_text().split("Linker script and memory map", 1)[1]
    out = {name: {"flash": 0, "ram": 0} for name, _ in PARTS}
    out["other"] = {"flash": 0, "ram": 0}
    pending = None
    for raw in text.splitlines():
        if raw.startswith(" .") or raw.startswith(" COMMON"):
            parts = raw.split()
            pending = parts[0]
            if len(parts) == 1:
                continue
        m = LINE.match(raw)
        if not m or pending is None:
            continue
        sect = m.group(1) or pending
        size = int(m.group(3), 16)
        if int(m.group(2), 16) == 0 and size == 0:
            continue
        fname = m.group(4)
        part = next((n for n, pat in PARTS if re.search(pat, fname)), "other")
        if FLASH.match(sect):
            out[part]["flash"] += size
        if RAM.match(sect):
            out[part]["ram"] += size
        pending = None
    return out


def main(paths: list[str]) -> int:
    report = {}
    for p in paths:
        target = Path(p).parent.name
        parts = parse(Path(p))
        report[target] = parts
        print(f"MAVLink board on {target} ({p}):")
        for name, v in parts.items():
            if v["flash"] or v["ram"]:
                print(f"  {name:48s} flash {v['flash']:6d} B   ram {v['ram']:6d} B")
        board_flash = sum(v["flash"] for n, v in parts.items()
                          if not n.startswith(("self-test", "startup")))
        total = sum(v["flash"] for v in parts.values())
        print(f"  {'sum of parts (string literals before merging)':48s} flash {total:6d} B")
        print(f"  {'MAVLink board (all but self-test and startup)':48s} flash {board_flash:6d} B")
        report[target]["board_flash_bytes"] = board_flash
        report[target]["image_flash_bytes"] = total
    print(json.dumps(report))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
