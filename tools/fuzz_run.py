#!/usr/bin/env python3
"""Runs the libFuzzer targets (build/fuzz/fuzz_<target>, firmware/fuzz.mk) one after the
other, each for --seconds, and prints one JSON line per target:

    {"target": "can", "seconds": 60, "execs": ..., "execs_per_s": ..., "coverage": ...,
     "features": ..., "corpus": ..., "findings": [...], "rc": 0}

Each target starts from its seed corpus (tests/fuzz/corpus/<target>/, never written) and a
working corpus in build/fuzz/corpus/<target>/ that grows from run to run; what breaks an
invariant (or trips ASan/UBSan) lands in build/fuzz/findings/<target>-*. Exit status 1 if
any target had a finding. Stdlib only."""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BUILD = ROOT / "build" / "fuzz"
SEEDS = ROOT / "tests" / "fuzz" / "corpus"


def run_target(target: str, seconds: int, workdir: Path = BUILD) -> dict:
    """One target for `seconds`; its working corpus and findings under workdir."""
    binary = BUILD / f"fuzz_{target}"
    if not binary.exists():
        raise SystemExit(f"fuzz_run: {binary} not built: run `make fuzz-build` (needs clang)")
    corpus = workdir / "corpus" / target
    findings = workdir / "findings"
    corpus.mkdir(parents=True, exist_ok=True)
    findings.mkdir(parents=True, exist_ok=True)
    before = set(findings.glob(f"{target}-*"))
    seeds = SEEDS / target
    cmd = [str(binary), f"-max_total_time={seconds}", "-print_final_stats=1", "-timeout=10",
           "-rss_limit_mb=2048", "-max_len=4096", f"-artifact_prefix={findings}/{target}-",
           str(corpus)] + ([str(seeds)] if seeds.is_dir() else [])
    t0 = time.monotonic()
    p = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                       errors="replace")
    wall = time.monotonic() - t0
    out = p.stdout
    stat = dict(re.findall(r"stat::(\w+):\s+(\d+)", out))
    cov = re.findall(r"\bcov: (\d+) ft: (\d+) corp: (\d+)", out)
    new = sorted(str(f) for f in set(findings.glob(f"{target}-*")) - before)
    broken = re.findall(r"invariant broken: .*|runtime error: .*|ERROR: AddressSanitizer: \S+", out)
    execs = int(stat.get("number_of_executed_units", 0))
    return {"target": target, "seconds": seconds, "wall_s": round(wall, 1), "execs": execs,
            "execs_per_s": int(execs / wall) if wall > 0 else 0,
            "coverage": int(cov[-1][0]) if cov else None,
            "features": int(cov[-1][1]) if cov else None,
            "corpus": int(cov[-1][2]) if cov else None,
            "findings": new, "what": sorted(set(broken))[:5], "rc": p.returncode}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=int, default=60)
    ap.add_argument("targets", nargs="+")
    a = ap.parse_args(argv)
    if a.seconds <= 0:
        raise SystemExit("fuzz_run: --seconds must be > 0")
    bad = 0
    for t in a.targets:
        r = run_target(t, a.seconds)
        print(json.dumps(r), flush=True)
        bad |= bool(r["findings"]) or r["rc"] != 0
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
