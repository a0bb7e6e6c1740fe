"""Writes the machine-computed part of tests/data/golden_outputs.json from the current build:
the thrust-word digests of the two paper cases' closed-loop fixed-point runs (100 s each) and
the output digests of every golden-vector case (host/afsmc/golden.py, host build of the
runner). The hand-checked steps in the same file are kept as they are: they are worked out
by hand, not computed.

    .venv/bin/python tools/golden_outputs.py            # show what would change
    .venv/bin/python tools/golden_outputs.py --write    # rewrite the file

Run it only for a deliberate change of the firmware's arithmetic (or of the golden inputs),
and commit the new file with the reason in the commit message: tests/test_golden_outputs.py
fails on any difference until then."""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data" / "golden_outputs.json"
PAPER = ("paper-known", "paper-uncertain")


def closed_loop(name: str) -> dict:
    from afsmc.firmware import FixedController
    from afsmc.metrics import u_sha256
    from afsmc.scenario import load_scenario
    from afsmc.sim import run_closed_loop

    sc = load_scenario(name)
    words = run_closed_loop(sc, FixedController(sc)).u_raw
    return {"steps": len(words), "u_sha256": u_sha256(words), "first": words[:4],
            "last": words[-1]}


def vectors() -> dict:
    from afsmc import golden

    subprocess.run(["make", "-s", "-C", str(ROOT), "build/host/golden_runner"], check=True)
    m = golden.generate(ROOT / "build" / "golden", ROOT / "build" / "host" / "golden_runner",
                        log=lambda *_: None)
    return {c["name"]: {k: c[k] for k in ("vec_sha256", "status", "steps_run", "out_sha256",
                                          "u_sha256", "sat_events")} for c in m["cases"]}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--write", action="store_true")
    a = ap.parse_args(argv)
    old = json.loads(DATA.read_text()) if DATA.exists() else {}
    new = dict(old)
    new["closed_loop"] = {n: closed_loop(n) for n in PAPER}
    new["vectors"] = vectors()
    changed = [k for k in ("closed_loop", "vectors") if old.get(k) != new[k]]
    for k in changed:
        for name in sorted(set(old.get(k, {})) | set(new[k])):
            if old.get(k, {}).get(name) != new[k].get(name):
                print(f"{k}.{name}: {old.get(k, {}).get(name)} -> {new[k].get(name)}")
    if a.write:
        DATA.write_text(json.dumps(new, indent=1) + "\n")
        print(f"wrote {DATA}")
    elif not changed:
        print("no change")
    return 0


if __name__ == "__main__":
    sys.exit(main())
