"""Mutated scenario files through the CLI (`afsmc sim`): wrong types, huge and tiny numbers,
NaN and infinities, deep nesting, unknown keys, broken and binary files. Every one ends in
exit 0 with finite, sane metrics, or in exit 2 with one line `afsmc: error: ...`: never a
traceback, a hang or a warning on stderr.

Most cases run through `afsmc.cli.main` in this process (fast); a sample runs as a real
subprocess, where a traceback or a RuntimeWarning would show on its stderr."""

from __future__ import annotations

import contextlib
import copy
import io
import json
import math
import random
import re
import signal
import subprocess
import sys
import tomllib
import warnings
from datetime import date, datetime
from pathlib import Path
from typing import Any

import pytest

from afsmc import cli
MAX_LENGTH_M = 1e5  # no error of a sane run comes near 100 km

ROOT = Path(__file__).resolve().parents[1]
BASE = tomllib.loads((ROOT / "host" / "afsmc" / "scenarios" / "paper-known.toml").read_text())
N_CASES = 360
CASE_TIME_LIMIT_S = 20
DURATION = "0.04"   # 20 control steps: enough to run every stage of the loop

ODD_VALUES: list[Any] = [
    10 ** 400, -(10 ** 400), 2 ** 62, 2 ** 63 - 1, -(2 ** 63), 2 ** 64, 0, -1, 1, 7,
    0.0, -0.0, 5e-324, 1e-320, -1e-300, 1e-12, 1e308, -1e308, 1.7976931348623157e308,
    1e30, -1e30, 1e9, 1e18, float("nan"), float("inf"), float("-inf"),
    "", "x", "1.0", "nan", "\n\t", "\u202e\u0000", True, False,
    [], [1.0], [float("nan")], ["a", 1], [[1.0, 2.0]], {}, {"a": 1}, {"kind": "sine"},
    date(2020, 1, 1), datetime(2020, 1, 1, 12, 0, 0),
]
ODD_KEYS = ["bogus", "", " ", "a\nb", "ключ", "x" * 300, "sim", "kind", "\u0007"]


# ---------------------------------------------------------------- a tiny TOML writer


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)  # JSON string escapes are TOML basic-string escapes
    if isinstance(v, (datetime, date)):
        return v.isoformat()
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{json.dumps(str(k))} = {_toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(type(v))


def to_toml(doc: dict[str, Any]) -> str:
    return "".join(f"{json.dumps(str(k))} = {_toml_value(v)}\n" for k, v in doc.items())


# ---------------------------------------------------------------- mutations


def _leaves(node: Any, path: tuple = ()) -> list[tuple]:
    out = []
    if isinstance(node, dict):
        for k, v in node.items():
            out.append(path + (k,))
            out.extend(_leaves(v, path + (k,)))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            out.append(path + (i,))
            out.extend(_leaves(v, path + (i,)))
    return out


def _set(doc: Any, path: tuple, value: Any) -> None:
    for p in path[:-1]:
        doc = doc[p]
    doc[path[-1]] = value


def _get(doc: Any, path: tuple) -> Any:
    for p in path:
        doc = doc[p]
    return doc


def _delete(doc: Any, path: tuple) -> None:
    for p in path[:-1]:
        doc = doc[p]
    del doc[path[-1]]


def _nested(depth: int, inner: str = "1") -> str:
    return "[" * depth + inner + "]" * depth


def mutated_files(rng: random.Random) -> list[tuple[str, bytes]]:
    """(label, file content) pairs: mostly single and multiple value mutations of the paper
    scenario, then structural and byte-level damage."""
    cases: list[tuple[str, bytes]] = []
    leaves = _leaves(BASE)
    while len(cases) < N_CASES - 30:
        doc = copy.deepcopy(BASE)
        labels = []
        for _ in range(rng.choice((1, 1, 1, 2, 3))):
            paths = _leaves(doc)
            path = rng.choice(paths) if paths else rng.choice(leaves)
            action = rng.random()
            try:
                if action < 0.3:
                    # same type, absurd size: the numbers a validation might let through
                    old = _get(doc, path)
                    if isinstance(old, float) and not isinstance(old, bool):
                        value = old * rng.choice((1e3, 1e6, 1e9, -1.0, 1e-6, 1e-12, 1e12))
                        _set(doc, path, value)
                        labels.append(f"{'.'.join(map(str, path))}*={value:g}")
                elif action < 0.8:
                    value = rng.choice(ODD_VALUES)
                    _set(doc, path, copy.deepcopy(value))
                    labels.append(f"{'.'.join(map(str, path))}={_toml_value(value)[:30]}")
                elif action < 0.87:
                    _delete(doc, path)
                    labels.append(f"del {'.'.join(map(str, path))}")
                else:
                    key = rng.choice(ODD_KEYS)
                    parent = doc
                    for p in path[:-1]:
                        parent = parent[p]
                    if isinstance(parent, dict):
                        parent[key] = rng.choice(ODD_VALUES[:30])
                        labels.append(f"add {key[:20]!r}")
            except (KeyError, IndexError, TypeError):
                continue
        try:
            text = to_toml(doc)
        except TypeError:
            continue
        cases.append((" & ".join(labels) or "unchanged", text.encode()))
    good = to_toml(BASE)
    cases += [
        ("empty file", b""),
        ("binary garbage", bytes(rng.randrange(256) for _ in range(512))),
        ("NUL bytes", good.encode()[:200] + b"\0\0\0" + good.encode()[200:]),
        ("UTF-16", good.encode("utf-16")),
        ("latin-1 byte", good.encode().replace(b"paper", b"p\xe4per")),
        ("truncated", good.encode()[: len(good) // 2]),
        ("5000 nested arrays", f"x = {_nested(5000)}\n".encode()),
        ("5000 nested inline tables", ("x = " + "{a = " * 5000 + "1" + "}" * 5000 + "\n").encode()),
        ("nested centres", good.replace("centers = [", f"centers = [{_nested(900, '0.0')}, ").encode()),
        ("nested table keys", ("[" + ".".join(["a"] * 3000) + "]\n").encode()),
        ("duplicate key", (good + '"name" = "again"\n').encode()),
        ("a huge string", good.replace('"paper-known"', json.dumps("n" * 200_000), 1).encode()),
        ("a line of 1e6 digits", good.replace("1000", "1" * 100_000, 1).encode()),
        ("array of 100k numbers", good.replace(
            "centers = [", "centers = [" + ", ".join("0.0" for _ in range(100_000)) + ", ").encode()),
        ("only a table header", b"[sim]\n"),
        ("sim as an array", good.replace('"sim" = {', '"sim" = [{').replace(
            '"control_rate_hz" = 500}', '"control_rate_hz" = 500}]').encode()),
        ("components as a table", good.replace('"components" = [', '"components" = {"x" = [').replace(
            "}]}", "}]}}", 1).encode()),
        ("CRLF line ends", good.replace("\n", "\r\n").encode()),
        ("BOM", b"\xef\xbb\xbf" + good.encode()),
        ("control character", good.replace('"paper-known"', '"pa\\u0007per"').encode()),
    ]
    return cases


# ---------------------------------------------------------------- running


def _finite_and_sane(metrics: dict[str, Any]) -> str | None:
    for k, v in metrics.items():
        if isinstance(v, bool) or v is None or isinstance(v, str):
            continue
        if isinstance(v, (int, float)) and not math.isfinite(v):
            return f"{k} = {v}"
    for k in ("rms_error_m", "max_error_m", "max_error_late_m"):
        if not metrics[k] <= MAX_LENGTH_M:
            return f"{k} = {metrics[k]} beyond {MAX_LENGTH_M} m"
    return None


class _TooSlow(Exception):
    pass


def _alarm(signum, frame):
    raise _TooSlow()


_PROGRESS = re.compile(r"^afsmc: .+: t = [0-9.]+/[0-9.]+ s \( *[0-9]+ %\), wall ")


def without_progress(stderr: str) -> str:
    """stderr without the run's progress lines (afsmc.sim.Progress), which are not errors."""
    return "".join(ln for ln in stderr.splitlines(keepends=True) if not _PROGRESS.match(ln))


def run_in_process(path: Path, out: Path, controller: str) -> tuple[int, str, list[str]]:
    err, outbuf = io.StringIO(), io.StringIO()
    old = signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(CASE_TIME_LIMIT_S)
    try:
        with warnings.catch_warnings(record=True) as caught, \
                contextlib.redirect_stderr(err), contextlib.redirect_stdout(outbuf):
            warnings.simplefilter("always")
            rc = cli.main(["sim", str(path), "--duration", DURATION, "--no-figures",
                           "--out", str(out), "--controller", controller])
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
    return rc, without_progress(err.getvalue()), [str(w.message) for w in caught]


def test_generated_mutated_scenarios_end_in_sane_metrics_or_one_line_errors(tmp_path):
    rng = random.Random(20261216)
    cases = mutated_files(rng)
    assert len(cases) >= 300
    bad: list[str] = []
    outcomes = {"ok": 0, "error": 0}
    for n, (label, content) in enumerate(cases):
        path = tmp_path / f"case{n:03d}.toml"
        path.write_bytes(content)
        out = tmp_path / f"out{n:03d}"
        controller = "fixed" if n % 4 == 3 else "float"
        try:
            rc, err, caught = run_in_process(path, out, controller)
        except _TooSlow:
            bad.append(f"#{n} {label}: no answer within {CASE_TIME_LIMIT_S} s")
            continue
        except BaseException as exc:  # noqa: BLE001 - anything escaping main is the finding
            bad.append(f"#{n} {label}: {type(exc).__name__}: {exc}"[:300])
            continue
        if caught:
            bad.append(f"#{n} {label}: warning {caught[0][:200]}")
        if rc == 0:
            outcomes["ok"] += 1
            problem = _finite_and_sane(json.loads((out / "metrics.json").read_text()))
            if problem or err:
                bad.append(f"#{n} {label}: exit 0 but {problem or 'stderr ' + err[:200]}")
        else:
            outcomes["error"] += 1
            lines = err.splitlines()
            if rc != 2 or len(lines) != 1 or not lines[0].startswith("afsmc: error: "):
                bad.append(f"#{n} {label}: exit {rc}, stderr {err[:300]!r}")
    print(f"{len(cases)} mutated scenarios: {outcomes}")
    assert not bad, "\n".join(bad[:30])
    assert outcomes["ok"] >= 10 and outcomes["error"] >= 100  # both kinds were exercised


SUBPROCESS_SAMPLE = [
    "plant.mass_kg=1" + "0" * 400, "controller.gamma=1e9", "initial.velocity_m_s=1e30",
    "disturbance.components=[{kind='noise',std_N=1e308,cutoff_hz=1.0,seed=1}]",
    "disturbance.components=[{kind='sine',amplitude_N=1.0,frequency_hz=1e308}]",
    "disturbance.components=[{kind='noise',std_N=1.0,cutoff_hz=1.0,seed=-1}]",
    "sim.plant_rate_hz=1000000000", "sim.plant_rate_hz=4611686018427387904",
    "controller.phi=5e-324", "x=" + _nested(3000),
]


@pytest.mark.parametrize("override", SUBPROCESS_SAMPLE, ids=lambda s: s[:40])
def test_the_probe_s_scenarios_give_one_line_errors_in_a_real_process(tmp_path, override):
    r = subprocess.run([sys.executable, "-m", "afsmc.cli", "sim", "paper-known", "--duration",
                        "0.5", "--no-figures", "--out", str(tmp_path), "--set", override],
                       capture_output=True, text=True, timeout=60, cwd=ROOT)
    lines = without_progress(r.stderr).splitlines()
    assert r.returncode == 2 and len(lines) == 1 and lines[0].startswith("afsmc: error: "), r.stderr
    assert "Traceback" not in r.stderr and "Warning" not in r.stderr


def test_a_deeply_nested_scenario_file_is_an_error_in_a_real_process(tmp_path):
    p = tmp_path / "deep.toml"
    p.write_text(f"x = {_nested(5000)}\n")
    r = subprocess.run([sys.executable, "-m", "afsmc.cli", "sim", str(p), "--out", str(tmp_path)],
                       capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "nested too deeply" in r.stderr, r.stderr
