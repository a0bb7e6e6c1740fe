"""`make mutate`: the mutation score per module, as JSON on stdout (the full report, with
every survivor, in build/mutate/report.json). Runs tools/mutate_c.py for firmware/core,
firmware/board, firmware/io (the sensor-mode modules) and firmware/mavlink, and
tools/mutate_host.py (cosmic-ray) for host/afsmc, all in one copy of the repository
(build/mutate/tree).

    python tools/mutate.py [--only core|board|mavlink|host]... [--quiet]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import mutate_c  # noqa: E402
import mutate_host  # noqa: E402

KEYS = ("score", "score_excl_equivalent", "run", "killed", "survived", "stillborn", "seconds")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--only", action="append", choices=[*mutate_c.MODULES, "host"])
    ap.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    a = ap.parse_args(argv)
    which = a.only or [*mutate_c.MODULES, "host"]
    log = (lambda *_: None) if a.quiet else (lambda s: print(s, file=sys.stderr, flush=True))
    t0 = time.monotonic()
    c_modules = [m for m in mutate_c.MODULES if m in which]
    if c_modules:
        mutate_c.prepare_tree(mutate_c.TREE)
    if "host" in which and (mutate_host.TREE != mutate_c.TREE or not c_modules):
        mutate_c.prepare_tree(mutate_host.TREE)
    report: dict = {}
    for mod in mutate_c.MODULES:
        if mod in which:
            report[f"firmware/{mod}"] = mutate_c.run_module(mod, mutate_c.DEFAULT_SAMPLE[mod], log)
    if "host" in which:
        report.update(mutate_host.run(list(mutate_host.MODULES), mutate_host.DEFAULT_SAMPLE))
    total = round(time.monotonic() - t0, 1)
    out = mutate_c.WORK / "report.json"
    if a.only and out.exists():   # a partial run updates its modules in the last report
        old = json.loads(out.read_text()).get("modules", {})
        old.update(report)
        report = old
    out.write_text(json.dumps({"seconds": total, "modules": report}, indent=1) + "\n")
    summary = {m: {k: r[k] for k in KEYS if k in r} for m, r in report.items()}
    summary["this_run_seconds"] = total
    def survivors(r: dict) -> list:
        if "modules" in r:   # the host: per Python module
            return [s for sub in r["modules"].values() for s in sub["survivors"]]
        return r["survivors"]

    summary["survivors"] = {m: [f"{s['mutant']}  [{s['line_text'][:60]}]"
                                + ("  (equivalent, see tools/mutate_accepted.json)"
                                   if s.get("accepted") else "")
                                for s in survivors(r)] for m, r in report.items()}
    print(json.dumps(summary, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
