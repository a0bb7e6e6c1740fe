"""The C unit tests of the firmware core (firmware/tests/test_*.c), built by `make` in a
normal and a -fsanitize=undefined,address build, run, and their output read line by line:
every RUN(case) in the source must print "ok <case>", and the summary must agree."""

from __future__ import annotations

import re
import subprocess
from functools import lru_cache
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SOURCES = sorted((ROOT / "firmware/tests").glob("test_*.c"))
BUILDS = ("normal", "sanitizer")


def _cases(src: Path) -> list[str]:
    return re.findall(r"^\s*RUN\((\w+)\);", src.read_text(), flags=re.M)


def _binary(src: Path, build: str) -> Path:
    return ROOT / "build/host/tests" / (src.stem + ("-san" if build == "sanitizer" else ""))


@lru_cache(maxsize=None)
def _run(src_name: str, build: str) -> tuple[int, str, str]:
    src = ROOT / "firmware/tests" / src_name
    binary = _binary(src, build)
    rel = binary.relative_to(ROOT)
    mk = subprocess.run(["make", "-C", str(ROOT), str(rel)], capture_output=True, text=True)
    assert mk.returncode == 0, f"make {rel} failed:\n{mk.stdout}\n{mk.stderr}"
    proc = subprocess.run([str(binary)], capture_output=True, text=True, timeout=300)
    return proc.returncode, proc.stdout, proc.stderr


PARAMS = [pytest.param(src.name, build, case, id=f"{src.stem}-{build}-{case}")
          for src in SOURCES for build in BUILDS for case in _cases(src)]


def test_there_are_c_unit_tests_to_run():
    assert len(SOURCES) >= 2 and all(_cases(s) for s in SOURCES)


@pytest.mark.parametrize("src_name,build,case", PARAMS)
def test_c_case_passes(src_name: str, build: str, case: str):
    rc, out, err = _run(src_name, build)
    lines = out.splitlines()
    failed = [ln for ln in lines if ln.startswith(f"FAIL {case}:")]
    assert not failed, failed[0]
    assert f"ok {case}" in lines, f"no result line for {case}; rc={rc}\n{out[-2000:]}\n{err[-2000:]}"


@pytest.mark.parametrize("src", SOURCES, ids=[s.stem for s in SOURCES])
@pytest.mark.parametrize("build", BUILDS)
def test_c_program_summary_agrees_and_sanitizer_is_silent(src: Path, build: str):
    rc, out, err = _run(src.name, build)
    n = len(_cases(src))
    m = re.search(r"^summary: passed=(\d+) failed=(\d+)$", out, flags=re.M)
    assert m, f"no summary line (crashed?) rc={rc}\n{out[-1500:]}\n{err[-3000:]}"
    assert (int(m.group(1)), int(m.group(2))) == (n, 0)
    assert rc == 0
    assert "runtime error" not in err and "AddressSanitizer" not in err, err[-3000:]
