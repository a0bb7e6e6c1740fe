#!/usr/bin/env python3
"""Prints the size report of the Cortex-M images from their size.json files (check_image.py).

usage: size_report.py build/<target>/size.json ...  (a table, then the same as JSON)"""

from __future__ import annotations

import json
import sys


def main(paths: list[str]) -> int:
    rows = [json.load(open(p)) for p in paths]
    cols = ("flash_bytes", "ram_bytes", "controller_flash_bytes", "step_flash_bytes",
            "state_bytes", "config_bytes", "stack_bytes")
    print(f"{'target':<15}" + "".join(f"{c.replace('_bytes', ''):>18}" for c in cols))
    for r in rows:
        print(f"{r['target']:<15}" + "".join(f"{str(r.get(c)):>18}" for c in cols))
    for r in rows:
        path = " -> ".join(r["stack_per_entry_point"].get("afsmc_step", {}).get("path", []))
        print(f"{r['target']}: worst stack path of afsmc_step: {path}; checks "
              f"{'passed' if r['checks']['passed'] else 'FAILED'}")
    print(json.dumps({r["target"]: {c: r.get(c) for c in cols} for r in rows}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
