#!/usr/bin/env python3
"""Appends the processor-in-the-loop images' sizes to build/mcu-size.txt (firmware/pil.mk).

usage: pil_size.py build/<target>/pil_board.json ... [build/<target>/pil_board_slcan.json ...]
       (a table, then the same as JSON; pil_board: MAVLink on the UART, pil_board_slcan: the
       CAN frames as SLCAN lines)

flash = text + rodata + data's load image; ram = .data + .bss (static). The stack is the
rest of the RAM; what a run used of it (the painted stack's high-water mark) is in that run's
metrics.json, target_metrics.stack_hwm_bytes."""

from __future__ import annotations

import json
import sys
from pathlib import Path

GOAL_M4 = {"flash_bytes": 24 * 1024, "ram_bytes": 8 * 1024}


def main(paths: list[str]) -> int:
    rows = []
    for p in paths:
        r = json.load(open(p))
        r["image"] = Path(p).stem
        rows.append(r)
    print()
    print("processor-in-the-loop board images (build/<target>/pil_board.elf: board, MAVLink, core, "
          "UART hal; pil_board_slcan.elf: board, CAN adapter, SLCAN, core, UART hal)")
    print(f"{'target':<15}{'image':<17}{'flash':>10}{'ram (static)':>14}{'controller':>12}  checks")
    for r in rows:
        print(f"{r['target']:<15}{r['image']:<17}{r['flash_bytes']:>10}{r['ram_bytes']:>14}"
              f"{r['controller_flash_bytes']:>12}  {'passed' if r['checks']['passed'] else 'FAILED'}")
    m4 = next((r for r in rows if r["target"] == "cortex-m4" and r["image"] == "pil_board"), None)
    if m4 is not None:
        ok = all(m4[k] <= v for k, v in GOAL_M4.items())
        print(f"goal for cortex-m4 with MAVLink: flash <= 24 KiB, RAM <= 8 KiB: {'met' if ok else 'NOT met'}")
    print(json.dumps({"pil": {f"{r['target']}/{r['image']}": {
        k: r[k] for k in ("flash_bytes", "ram_bytes", "controller_flash_bytes")} for r in rows}},
        indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
