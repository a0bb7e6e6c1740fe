"""Mutation testing of the C firmware: operator mutations applied one at a time to a copy of
the repository, rebuilt, and judged by the module's own tests (stop at the first failure).

No mutation tool for C installs from the registries this project uses (Debian, PyPI), so
this small runner applies the classic operators itself, on the source text outside comments,
strings and #include/#if lines:

    ROR   relational  <  <=  >  >=  ==  !=  (each to its neighbour: < <-> <=, == <-> !=)
    LCR   logical     && <-> ||
    AOR   arithmetic  binary + <-> -
    SGN   sign        a unary minus dropped
    CRP   constant    an integer literal N -> N + 1 and N - 1
    SDL   statement   a one-line assignment or call statement removed

Every candidate is listed; a deterministic sample per module (seeded by the module name,
stratified by operator) is run, so the run time stays bounded. A mutant that does not
compile (-Werror) is "stillborn" and not counted; one whose tests time out is killed.
score = killed / (killed + survived). Survivors accepted as equivalent are listed, with the
reason, in tools/mutate_accepted.json and reported apart (they still count as survivors in
`score`; `score_excl_equivalent` leaves them out).

    python tools/mutate_c.py [--module core|board|mavlink]... [--sample N] [--list] [--json OUT]
"""

from __future__ import annotations

import argparse
import json
import os
import random
import re
import shutil
import subprocess
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
WORK = ROOT / "build" / "mutate"
# MUTATE_C_TREE: another copy (e.g. beside a run that still uses the default one)
TREE = Path(os.environ["MUTATE_C_TREE"]).resolve() if os.environ.get("MUTATE_C_TREE") else WORK / "tree"
ACCEPTED = ROOT / "tools" / "mutate_accepted.json"
PYTEST = [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", "--no-header"]

# Per module: sources mutated, what to build (a failure is "stillborn"), and the tests run in
# order (the first failure kills). Artefacts the tests' own `make` calls would rebuild but do
# not use are marked old (-o) so they are not rebuilt for every mutant.
MODULES = {
    "core": {
        # fixed.h: the helpers' bodies, inline since issue 15; afsmc_config.c: afsmc_configure
        # and afsmc_reset, apart from the step since issue 15's flash pass, with the bounds
        # both share (afsmc_internal.h)
        "sources": ["firmware/core/afsmc.c", "firmware/core/afsmc_config.c",
                    "firmware/core/afsmc_internal.h", "firmware/core/fixed.c",
                    "firmware/include/afsmc/fixed.h"],
        "build": ["build/host/libafsmc.so", "build/host/golden_runner",
                  "build/host/tests/test_afsmc", "build/host/tests/test_fixed",
                  "build/host/tests/test_fixed_edges", "build/host/tests/test_fx_mul"],
        "old": [],
        # test_fx_mul: fixed.h's 16x16 product form (FX_MUL16 = 1, the M0+'s) built on the
        # host, against the exact product: the only host build that compiles that branch
        "tests": [["build/host/tests/test_afsmc"], ["build/host/tests/test_fixed"],
                  ["build/host/tests/test_fixed_edges"], ["build/host/tests/test_fx_mul"],
                  # the two paper cases' 100 s thrust words too (8 s): a rounding change in
                  # the boundary layer flips a few words in 50000 steps and no single step shows it
                  PYTEST + ["tests/test_core_exact.py", "tests/test_core_configure_edges.py",
                            "tests/test_golden_outputs.py", "tests/test_core_binding.py"]],
    },
    "board": {
        "sources": ["firmware/board/board.c", "firmware/board/board_can.c",
                    "firmware/board/tb_proto.c"],
        # libafsmc.so: the tests' reference (the package no longer builds it on load)
        "build": ["build/host/libthruster_board.so", "build/host/libafsmc_mav_inproc.so",
                  "build/host/libafsmc.so", "build/host/libafsmc_io.so"],
        "old": ["build/host/thruster-board", "build/host/libthruster_board-ubsan.so"],
        # the parameter table's scales are seen only through MAVLink's SI values
        "tests": [PYTEST + ["tests/test_board_edges.py", "tests/test_board_proto.py",
                            "tests/test_board_layer.py", "tests/test_board_faults.py",
                            "tests/test_board_sensor_mode.py", "tests/test_board_sensor_health.py",
                            "tests/test_mavlink_inproc_messages.py"]],
    },
    # the board's sensor-mode modules (issue 11): their C tests against hand-worked values,
    # then the host's tests of them through libafsmc_io.so
    "io": {
        "sources": ["firmware/sensor/ms5837.c", "firmware/sensor/sensor_health.c",
                    "firmware/estimator/depth_est.c",
                    "firmware/thrust/thrust_map.c"],
        "build": ["build/host/libafsmc_io.so", "build/host/tests/test_ms5837",
                  "build/host/tests/test_depth_est", "build/host/tests/test_thrust_map"],
        "old": [],
        "tests": [["build/host/tests/test_ms5837"], ["build/host/tests/test_depth_est"],
                  ["build/host/tests/test_thrust_map"],
                  PYTEST + ["tests/test_ms5837.py", "tests/test_estimator.py",
                            "tests/test_thrust_map.py", "tests/test_sensor_health.py",
                            "tests/test_board_sensor_health.py"]],
    },
    "mavlink": {
        "sources": ["firmware/mavlink/mav_link.c", "firmware/mavlink/mav_board.c",
                    "firmware/mavlink/f32_fixed.c"],
        "build": ["build/host/libafsmc_mav_inproc.so", "build/host/libafsmc_mavlink_f32.so",
                  "build/host/thruster-board", "build/host/libafsmc.so",
                  "build/host/libafsmc_mav_inproc-asan.so", "build/host/libafsmc_io.so"],
        "old": [],
        # in process first (fast), then the board process over UDP
        "tests": [PYTEST + ["tests/test_mavlink_inproc.py", "tests/test_mavlink_inproc_messages.py",
                            "tests/test_mavlink_f32.py", "tests/test_mavlink_board.py",
                            "tests/test_mavlink_signing.py", "tests/test_mavlink_bad_input.py",
                            "tests/test_sensor_mode_sil.py",
                            # last: the in-process tests again under ASan and UBSan
                            "tests/test_mavlink_asan.py"]],
    },
}
DEFAULT_SAMPLE = {"core": 60, "board": 50, "io": 50, "mavlink": 50}
TEST_TIMEOUT_S = 240


@dataclass
class Mutant:
    file: str
    line: int          # 1-based
    col: int           # 0-based, in the line
    op: str
    orig: str
    repl: str
    text: str          # the original line, stripped

    @property
    def key(self) -> str:
        return f"{self.file}:{self.line}:{self.col}:{self.op}:{self.orig}->{self.repl}"


# ---------------------------------------------------------------- candidates


def mask_c(src: str) -> str:
    """src with comments and string/char literals blanked (same length, newlines kept)."""
    out = list(src)
    i, n = 0, len(src)
    while i < n:
        c = src[i]
        if src.startswith("/*", i):
            j = src.find("*/", i + 2)
            j = n if j < 0 else j + 2
        elif src.startswith("//", i):
            j = src.find("\n", i)
            j = n if j < 0 else j
        elif c in "\"'":
            j = i + 1
            while j < n and src[j] != c:
                j += 2 if src[j] == "\\" else 1
            j += 1
        else:
            i += 1
            continue
        for k in range(i, min(j, n)):
            if out[k] != "\n":
                out[k] = " "
        i = j
    return "".join(out)


TOKEN = re.compile(r"<<=|>>=|<<|>>|<=|>=|==|!=|&&|\|\||->|\+\+|--|\+=|-=|[<>+\-]|"
                   r"\b(?:0[xX][0-9a-fA-F]+|\d+)[uUlL]*\b")
ROR = {"<": "<=", "<=": "<", ">": ">=", ">=": ">", "==": "!=", "!=": "=="}
LCR = {"&&": "||", "||": "&&"}
DECL = re.compile(r"^\s*(const\s+|static\s+|volatile\s+)*(unsigned|signed|int|long|short|char|"
                  r"bool|size_t|float|double|void|[a-z_][a-z0-9_]*_t)\b")
NO_DELETE = re.compile(r"^\s*(return|break|continue|goto|case|default|else|\(void\))\b")


def _prev_sig(masked: str, pos: int) -> str:
    j = pos - 1
    while j >= 0 and masked[j] in " \t\n":
        j -= 1
    return masked[j] if j >= 0 else ""


def candidates(rel: str) -> list[Mutant]:
    src = (ROOT / rel).read_text()
    masked = mask_c(src)
    out: list[Mutant] = []
    lines, mlines = src.split("\n"), masked.split("\n")
    offset = 0
    prev_end = ";"
    for ln, (line, m) in enumerate(zip(lines, mlines), start=1):
        start = offset
        offset += len(line) + 1
        s = m.strip()
        if not s:
            continue
        if s.startswith("#") and not s.startswith("#define"):
            prev_end = ";"
            continue
        if "typedef char" in s or "_Static_assert" in s:
            continue
        body = m
        if s.startswith("#define"):   # mutate the replacement text only
            mm = re.match(r"\s*#define\s+\w+(\([^)]*\))?", m)
            body = " " * mm.end() + m[mm.end():]
        for t in TOKEN.finditer(body):
            tok, col = t.group(0), t.start()
            if tok in ROR:
                out.append(Mutant(rel, ln, col, "ROR", tok, ROR[tok], line.strip()))
            elif tok in LCR:
                out.append(Mutant(rel, ln, col, "LCR", tok, LCR[tok], line.strip()))
            elif tok in "+-":
                prev = _prev_sig(masked, start + col)
                binary = prev.isalnum() or prev in "_)]"
                if binary:
                    out.append(Mutant(rel, ln, col, "AOR", tok, "-" if tok == "+" else "+",
                                      line.strip()))
                elif tok == "-":
                    out.append(Mutant(rel, ln, col, "SGN", "-", "", line.strip()))
            elif tok[0].isdigit():
                num = re.match(r"(0[xX][0-9a-fA-F]+|\d+)", tok).group(1)
                suf = tok[len(num):]
                v = int(num, 0)
                fmt = (lambda x: hex(x)) if num.lower().startswith("0x") else str
                out.append(Mutant(rel, ln, col, "CRP", tok, fmt(v + 1) + suf, line.strip()))
                if v > 0:
                    out.append(Mutant(rel, ln, col, "CRP", tok, fmt(v - 1) + suf, line.strip()))
        # one-line statement (the line before ended a statement or opened a block)
        if (prev_end in ";{}" and s.endswith(";") and not s.startswith("#")
                and not DECL.match(m) and not NO_DELETE.match(m)
                and ("=" in s.replace("==", "").replace("!=", "").replace("<=", "")
                     .replace(">=", "") or re.match(r"^[A-Za-z_]\w*\s*\(", s))
                and s.count(";") == 1 and "{" not in s and "}" not in s):
            col = len(line) - len(line.lstrip())
            out.append(Mutant(rel, ln, col, "SDL", line.strip(), ";", line.strip()))
        prev_end = s[-1] if s else prev_end
    return out


def apply(m: Mutant) -> str:
    lines = (ROOT / m.file).read_text().split("\n")
    line = lines[m.line - 1]
    if m.op == "SDL":
        lines[m.line - 1] = line[:m.col] + ";"
    else:
        assert line[m.col:m.col + len(m.orig)] == m.orig, (m, line)
        lines[m.line - 1] = line[:m.col] + m.repl + line[m.col + len(m.orig):]
    return "\n".join(lines)


def sample(cands: list[Mutant], n: int, seed: str) -> list[Mutant]:
    """n mutants, stratified by operator in proportion to the candidates, deterministic."""
    if n >= len(cands):
        return list(cands)
    rng = random.Random(seed)
    by_op: dict[str, list[Mutant]] = {}
    for c in cands:
        by_op.setdefault(c.op, []).append(c)
    picked: list[Mutant] = []
    for op in sorted(by_op):
        k = max(1, round(n * len(by_op[op]) / len(cands)))
        picked += rng.sample(by_op[op], min(k, len(by_op[op])))
    rng.shuffle(picked)
    return sorted(picked[:n], key=lambda m: (m.file, m.line, m.col, m.repl))


# ---------------------------------------------------------------- the copy and the runs


def prepare_tree(tree: Path = TREE) -> None:
    """A copy of the tracked files plus the generated inputs the builds need (MAVLink headers,
    golden vectors, the parameter table's outputs, which the host tests read), a .venv whose
    install stamp is newer than the copy (no reinstall)."""
    if tree.exists():
        shutil.rmtree(tree)
    tree.mkdir(parents=True)
    files = subprocess.run(["git", "ls-files", "-co", "--exclude-standard"], cwd=ROOT,
                           capture_output=True, text=True, check=True).stdout.split("\n")
    for f in filter(None, files):
        src = ROOT / f
        if src.is_file():
            dst = tree / f
            dst.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dst)
    for d in ("build/mavlink", "build/golden", "build/generated"):
        if (ROOT / d).exists():
            shutil.copytree(ROOT / d, tree / d, symlinks=True)
    venv = tree / ".venv"
    venv.mkdir()
    for entry in (ROOT / ".venv").iterdir():
        if entry.name != ".installed":
            (venv / entry.name).symlink_to(entry)
    (tree / "build").mkdir(exist_ok=True)
    (venv / ".installed").touch()
    (tree / "build" / ".sysdeps").touch()
    for stamp in (tree / "build/mavlink/.python-dialect",):
        if stamp.exists():
            stamp.touch()


def env_for(module: str, tree: Path = TREE) -> dict[str, str]:
    env = dict(os.environ)
    old = [".venv/.installed", "build/.sysdeps", "build/mavlink/.python-dialect",
           *MODULES[module]["old"]]
    env["MAKEFLAGS"] = " ".join(f"-o {o}" for o in old)
    env["PYTHONPATH"] = str(tree / "host")
    env.pop("AFSMC_LIB", None)
    env.pop("AFSMC_BOARD_LIB", None)
    return env


def build(module: str, env: dict[str, str], tree: Path = TREE) -> tuple[bool, str]:
    p = subprocess.run(["make", "-s", *MODULES[module]["build"]], cwd=tree, env=env,
                       capture_output=True, text=True)
    return p.returncode == 0, (p.stdout + p.stderr)[-1500:]


def run_tests(module: str, env: dict[str, str], tree: Path = TREE,
              tests: list[list[str]] | None = None) -> tuple[str, str]:
    """("killed", which test) or ("survived", "")."""
    for cmd in tests or MODULES[module]["tests"]:
        try:
            p = subprocess.run(cmd, cwd=tree, env=env, capture_output=True, text=True,
                               timeout=TEST_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            return "killed", f"timeout ({TEST_TIMEOUT_S} s): {' '.join(cmd[-3:])}"
        if p.returncode != 0:
            failed = re.findall(r"^(?:FAILED|ERROR) (\S+)", p.stdout, flags=re.M)
            fails = re.findall(r"^FAIL (\w+)", p.stdout, flags=re.M)
            what = (failed or fails or [f"{Path(cmd[0]).name} exit {p.returncode}"])[0]
            return "killed", what
    return "survived", ""


def run_module(module: str, n: int, log, keys: set[str] | None = None) -> dict:
    """The module's sample of n mutants, or (keys) only those mutants, e.g. the survivors of
    an earlier run replayed after new tests."""
    spec = MODULES[module]
    cands = [c for f in spec["sources"] for c in candidates(f)]
    muts = sample(cands, n, module)
    if keys is not None:
        muts = [m for m in cands if m.key in keys]
    env = env_for(module)
    ok, out = build(module, env)
    if not ok:
        raise SystemExit(f"{module}: the unmutated copy does not build:\n{out}")
    status, what = run_tests(module, env)
    if status != "survived":
        raise SystemExit(f"{module}: the unmutated copy fails its tests ({what})")
    accepted = json.loads(ACCEPTED.read_text()) if ACCEPTED.exists() else {}
    # an accepted key that names no candidate any more (its line moved or changed) must be
    # reviewed again under its new key, not silently dropped
    keys_now = {c.key for c in cands}
    stale = sorted(k for k in accepted if any(k.startswith(f + ":") for f in spec["sources"])
                   and k not in keys_now)
    for k in stale:
        log(f"[{module}] accepted but no longer a candidate (review it again): {k}")
    results = []
    t0 = time.monotonic()
    for i, m in enumerate(muts, 1):
        path = TREE / m.file
        original = path.read_text()
        path.write_text(apply(m))
        try:
            ok, out = build(module, env)
            if not ok:
                status, what = "stillborn", out.strip().splitlines()[-1] if out.strip() else ""
            else:
                status, what = run_tests(module, env)
        finally:
            path.write_text(original)
        results.append({**asdict(m), "status": status, "by": what,
                        "accepted": accepted.get(m.key)})
        log(f"[{module} {i}/{len(muts)} {time.monotonic() - t0:.0f}s] {status:9s} {m.file}:{m.line} "
            f"{m.op} {m.orig!r}->{m.repl!r}  {what[:70]}")
    build(module, env)  # leave the copy built from the unmutated sources
    killed = sum(r["status"] == "killed" for r in results)
    survived = [r for r in results if r["status"] == "survived"]
    equivalent = [r for r in survived if r["accepted"]]
    return {
        "candidates": len(cands), "run": len(muts), "killed": killed,
        "survived": len(survived), "stillborn": sum(r["status"] == "stillborn" for r in results),
        "score": round(killed / max(1, killed + len(survived)), 4),
        "score_excl_equivalent": round(killed / max(1, killed + len(survived) - len(equivalent)), 4),
        "seconds": round(time.monotonic() - t0, 1),
        "accepted_stale": stale,
        "survivors": [{"mutant": r["key"] if "key" in r else Mutant(**{k: r[k] for k in
                       ("file", "line", "col", "op", "orig", "repl", "text")}).key,
                       "line_text": r["text"], "accepted": r["accepted"]} for r in survived],
    }


def rekey(modules: list[str], window: int = 40) -> int:
    """Accepted keys name a line; an edit above it moves it. Each stale key is moved to the
    one candidate (within `window` lines) of the same file with the same column, operator and
    change; the moves are printed for review, and a key with no such candidate, or more than
    one, is left for a person."""
    accepted = json.loads(ACCEPTED.read_text())
    moved = {}
    for mod in modules:
        cands = [c for f in MODULES[mod]["sources"] for c in candidates(f)]
        now = {c.key for c in cands}
        for k in [k for k in accepted if k not in now
                  and any(k.startswith(f + ":") for f in MODULES[mod]["sources"])]:
            f, line, col, op, change = k.split(":", 4)
            near = sorted((abs(c.line - int(line)), c.key) for c in cands
                          if c.file == f and c.col == int(col) and c.op == op
                          and f"{c.orig}->{c.repl}" == change and c.key not in accepted
                          and abs(c.line - int(line)) <= window)
            if len(near) > 1:
                print(f"left   {k} (ambiguous: {len(near)} candidates make that change within "
                      f"{window} lines; review it by hand)")
            elif near:
                moved[k] = near[0][1]
                print(f"moved  {k}\n    -> {near[0][1]}")
            else:
                print(f"left   {k} (no candidate within {window} lines: review it by hand)")
    if moved:
        ACCEPTED.write_text(json.dumps({moved.get(k, k): v for k, v in accepted.items()},
                                       indent=1) + "\n")
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--module", action="append", choices=sorted(MODULES))
    ap.add_argument("--sample", type=int, help="mutants per module (default: per-module sizes)")
    ap.add_argument("--list", action="store_true", help="count the candidates and exit")
    ap.add_argument("--json", type=Path, default=WORK / "c-results.json")
    ap.add_argument("--quiet", action="store_true")
    ap.add_argument("--keys", type=Path, help="JSON list of mutant keys: run only those")
    ap.add_argument("--rekey", action="store_true",
                    help="move accepted keys whose line moved to the nearest candidate with the "
                         "same column, operator and text change, print each move, and exit")
    a = ap.parse_args(argv)
    modules = a.module or list(MODULES)
    if a.rekey:
        return rekey(modules)
    keys = set(json.loads(a.keys.read_text())) if a.keys else None
    if a.list:
        for mod in modules:
            cands = [c for f in MODULES[mod]["sources"] for c in candidates(f)]
            ops: dict[str, int] = {}
            for c in cands:
                ops[c.op] = ops.get(c.op, 0) + 1
            print(mod, len(cands), ops)
        return 0
    log = (lambda *_: None) if a.quiet else (lambda s: print(s, file=sys.stderr, flush=True))
    prepare_tree()
    report = {}
    for mod in modules:
        report[f"firmware/{mod}"] = run_module(mod, a.sample or DEFAULT_SAMPLE[mod], log, keys)
    a.json.parent.mkdir(parents=True, exist_ok=True)
    a.json.write_text(json.dumps(report, indent=1) + "\n")
    print(json.dumps(report, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
