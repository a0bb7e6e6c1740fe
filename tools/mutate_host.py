"""Mutation testing of the host package (host/afsmc) with cosmic-ray (the `mutate` extra of
host/pyproject.toml), in the copy of the repository that tools/mutate_c.py prepares
(build/mutate/tree: cosmic-ray mutates files in place).

The modules are the host's computations: the plant, the disturbance, the reference
trajectory and scenario validation, the closed loop, the metrics, the float reference and
the one SI <-> raw conversion. Not mutated: the VM and its transports (afsmc.vm,
afsmc.transport.vcan*), the other transports and the CLI, plotting and file output (I/O
glue, exercised end to end by the SIL and CLI tests, whose runs are too long for one run
per mutant).

Operators kept (the same families as the C runner): comparisons to their neighbour
(< <-> <=, > <-> >=, == <-> !=, is <-> is not, in <-> not in), + <-> -, * <-> /, a unary
minus dropped or added, numbers +-1, True <-> False, and <-> or, `not` added, a loop run
zero times, a break/continue swap. Each module runs all of its kept mutants, or a
deterministic sample of --sample of them when there are more. score = killed /
(killed + survived); incompetent mutants (the module no longer imports) are not counted.

    python tools/mutate_host.py [--module NAME]... [--sample N] [--list] [--json OUT]
"""

from __future__ import annotations

import argparse
import json
import os
import random
import re
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
WORK = ROOT / "build" / "mutate"
# MUTATE_TREE: another copy, so that the host can run beside a C run
TREE = Path(os.environ["MUTATE_TREE"]).resolve() if os.environ.get("MUTATE_TREE") else WORK / "tree"
ACCEPTED = ROOT / "tools" / "mutate_accepted.json"
PYTEST = "python -m pytest -x -q -p no:cacheprovider --no-header"

MODULES = {
    "metrics": ("host/afsmc/metrics.py", "tests/test_host_exact.py"),
    "sim": ("host/afsmc/sim.py", "tests/test_host_exact.py tests/test_progress.py"),
    # test_sil_hot_path: the RK4 in locals (issue 15) bit for bit against step()
    "plant": ("host/afsmc/plant.py", "tests/test_host_exact.py tests/test_bench_plant.py "
              "tests/test_sil_hot_path.py"),
    "disturbance": ("host/afsmc/disturbance.py",
                    "tests/test_host_exact.py tests/test_bench_plant.py"),
    "scenario": ("host/afsmc/scenario.py",
                 # the in-process ones (the others run the CLI in a subprocess per case)
                 # (with the sensor mode's tables and the faults': issues 11, 12; -k also
                 # matches a test's module name)
                 "tests/test_host_exact.py tests/test_bench_scenario.py tests/test_sensor_mode.py "
                 "tests/test_faults_config.py -k 'bundled or overrides_a_dotted or initial_depth "
                 "or host_exact or test_sensor_mode or test_faults_config'"),
    "reference": ("host/afsmc/reference.py",
                  "tests/test_host_exact.py tests/test_bench_reference.py -k 'not tanh'"),
    "convert": ("host/afsmc/firmware/convert.py",
                "tests/test_host_exact.py tests/test_core_binding.py tests/test_core_exact.py "
                # the sensor mode's words: the board's own tests take them (issue 11)
                "tests/test_sensor_mode.py tests/test_board_sensor_mode.py tests/test_faults_config.py"),
}
DEFAULT_SAMPLE = 25
TIMEOUT_S = 120.0

KEEP = re.compile(
    r"^core/(ReplaceComparisonOperator_(Lt_LtE|LtE_Lt|Gt_GtE|GtE_Gt|Eq_NotEq|NotEq_Eq|Is_IsNot|"
    r"IsNot_Is|In_NotIn|NotIn_In)|ReplaceBinaryOperator_(Add_Sub|Sub_Add|Mul_Div|Div_Mul)|"
    r"ReplaceUnaryOperator_(Delete_USub|UAdd_USub|USub_UAdd)|NumberReplacer|"
    r"ReplaceTrueWithFalse|ReplaceFalseWithTrue|ReplaceAndWithOr|ReplaceOrWithAnd|AddNot|"
    r"ZeroIterationForLoop|ReplaceBreakWithContinue|ReplaceContinueWithBreak)$")


def config(name: str) -> Path:
    path, tests = MODULES[name]
    cfg = TREE.parent / f"cr-{TREE.name}-{name}.toml"
    cfg.write_text(
        "[cosmic-ray]\n"
        f'module-path = "{path}"\n'
        f"timeout = {TIMEOUT_S}\n"
        "excluded-modules = []\n"
        f'test-command = "{PYTEST} {tests}"\n'
        "\n[cosmic-ray.distributor]\nname = \"local\"\n")
    return cfg


def env() -> dict[str, str]:
    e = dict(os.environ)
    e["PYTHONPATH"] = str(TREE / "host")
    e["MAKEFLAGS"] = "-o .venv/.installed -o build/.sysdeps -o build/mavlink/.python-dialect"
    e["PATH"] = f"{Path(sys.executable).parent}:{e.get('PATH', '')}"
    return e


def init(name: str, n: int) -> tuple[Path, int, int]:
    """A session with only the kept operators, sampled to n. Returns (db, all, kept)."""
    from cosmic_ray.work_db import WorkDB, use_db
    from cosmic_ray.work_item import WorkResult, WorkerOutcome

    cfg = config(name)
    db = TREE.parent / f"cr-{TREE.name}-{name}.sqlite"
    db.unlink(missing_ok=True)
    subprocess.run(["cosmic-ray", "init", str(cfg), str(db)], cwd=TREE, env=env(), check=True)
    with use_db(str(db), WorkDB.Mode.open) as wdb:
        items = list(wdb.pending_work_items)
        kept = [i for i in items if all(KEEP.match(m.operator_name) for m in i.mutations)]
        # the order the database gives is not the same from one init to the next: sort, so
        # that the sample (seeded by the module's name) is the same mutants every run
        kept.sort(key=lambda i: [(str(m.module_path), tuple(m.start_pos), m.operator_name,
                                  m.occurrence) for m in i.mutations])
        rng = random.Random(name)
        run = set(i.job_id for i in (rng.sample(kept, n) if len(kept) > n else kept))
        for i in items:
            if i.job_id not in run:
                wdb.set_result(i.job_id, WorkResult(output="not sampled",
                                                    worker_outcome=WorkerOutcome.SKIPPED))
    return db, len(items), len(kept)


def report(name: str, db: Path, n_all: int, n_kept: int, seconds: float) -> dict:
    from cosmic_ray.work_db import WorkDB, use_db
    from cosmic_ray.work_item import TestOutcome, WorkerOutcome

    killed = survived = incompetent = 0
    survivors = []
    with use_db(str(db), WorkDB.Mode.open) as wdb:
        for item, res in wdb.completed_work_items:
            if res.worker_outcome == WorkerOutcome.SKIPPED:
                continue
            if res.test_outcome == TestOutcome.KILLED:
                killed += 1
            elif res.test_outcome == TestOutcome.SURVIVED:
                survived += 1
                m = item.mutations[0]
                line = (TREE / m.module_path).read_text().split("\n")[m.start_pos[0] - 1].strip()
                survivors.append({"mutant": f"{m.module_path}:{m.start_pos[0]}:{m.start_pos[1]} "
                                            f"{m.operator_name.split('/')[-1]} #{m.occurrence}",
                                  "line_text": line})
            else:
                incompetent += 1
    return {"candidates": n_all, "kept_operators": n_kept, "run": killed + survived + incompetent,
            "killed": killed, "survived": survived, "incompetent": incompetent,
            "score": round(killed / max(1, killed + survived), 4), "seconds": round(seconds, 1),
            "survivors": survivors}


def run(names: list[str], sample: int) -> dict:
    """Runs the modules; returns {"host/afsmc": {...totals..., "modules": {...}}}."""
    accepted = json.loads(ACCEPTED.read_text()) if ACCEPTED.exists() else {}
    out = {}
    for name in names:
        t0 = time.monotonic()
        db, n_all, n_kept = init(name, sample)
        subprocess.run(["cosmic-ray", "exec", str(config(name)), str(db)], cwd=TREE, env=env(),
                       check=True)
        r = out[name] = report(name, db, n_all, n_kept, time.monotonic() - t0)
        for s in r["survivors"]:
            s["accepted"] = accepted.get(s["mutant"])
        print(f"[host {name}] {r['killed']}/{r['killed'] + r['survived']} killed "
              f"({r['incompetent']} incompetent) in {r['seconds']:.0f} s", file=sys.stderr,
              flush=True)
    k = sum(r["killed"] for r in out.values())
    s = sum(r["survived"] for r in out.values())
    eq = sum(1 for r in out.values() for x in r["survivors"] if x["accepted"])
    return {"host/afsmc": {"run": sum(r["run"] for r in out.values()), "killed": k,
                           "survived": s, "stillborn": sum(r["incompetent"] for r in out.values()),
                           "score": round(k / max(1, k + s), 4),
                           "score_excl_equivalent": round(k / max(1, k + s - eq), 4),
                           "seconds": round(sum(r["seconds"] for r in out.values()), 1),
                           "modules": out}}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--module", action="append", choices=sorted(MODULES))
    ap.add_argument("--sample", type=int, default=DEFAULT_SAMPLE)
    ap.add_argument("--list", action="store_true")
    ap.add_argument("--json", type=Path, default=WORK / "host-results.json")
    a = ap.parse_args(argv)
    if not (TREE / "host" / "afsmc").exists() or os.environ.get("MUTATE_TREE"):
        sys.path.insert(0, str(ROOT / "tools"))
        import mutate_c
        mutate_c.prepare_tree(TREE)
    names = a.module or list(MODULES)
    if a.list:
        for name in names:
            _, n_all, n_kept = init(name, a.sample)
            print(name, n_all, n_kept)
        return 0
    summary = run(names, a.sample)
    a.json.parent.mkdir(parents=True, exist_ok=True)
    a.json.write_text(json.dumps(summary, indent=1) + "\n")
    print(json.dumps(summary, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
