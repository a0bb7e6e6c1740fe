"""The libFuzzer targets (tests/fuzz/fuzz_*.c, firmware/fuzz.mk): every input that once broke
an invariant (tests/fuzz/regressions/<target>/) and every seed (tests/fuzz/corpus/<target>/)
runs clean, and a short fuzz of each target from its seeds (FUZZ_TEST_S seconds, default 10)
finds nothing. `make fuzz FUZZ_S=...` is the long run."""

from __future__ import annotations

import importlib.util
import os
import shutil
import subprocess
from pathlib import Path

import pytest

from support import REPO_ROOT

TARGETS = ("can", "mavlink", "core", "params", "sensor")
BUILD = REPO_ROOT / "build" / "fuzz"
FUZZ_TEST_S = int(os.environ.get("FUZZ_TEST_S", "10"))

pytestmark = pytest.mark.skipif(shutil.which("clang") is None,
                                reason="clang is not installed (scripts/install-system-deps.sh "
                                       "installs clang and libclang-rt-14-dev)")


@pytest.fixture(scope="module")
def built():
    subprocess.run(["make", "-s", "-C", str(REPO_ROOT), "fuzz-build"], check=True,
                   stdout=subprocess.DEVNULL)


def _inputs(kind: str, target: str) -> list[Path]:
    d = REPO_ROOT / "tests" / "fuzz" / kind / target
    return sorted(p for p in d.iterdir() if p.is_file()) if d.is_dir() else []


@pytest.mark.parametrize("target", TARGETS)
def test_every_regression_and_seed_input_runs_clean(built, target):
    files = _inputs("regressions", target) + _inputs("corpus", target)
    assert _inputs("corpus", target), f"no seed corpus for {target}: run tools/fuzz_seeds.py"
    r = subprocess.run([str(BUILD / f"fuzz_{target}"), *map(str, files)], capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-3000:]
    assert r.stderr.count("Executed ") == len(files)


@pytest.mark.parametrize("target", TARGETS)
def test_a_short_fuzz_from_the_seeds_finds_nothing(built, target, tmp_path):
    spec = importlib.util.spec_from_file_location("fuzz_run", REPO_ROOT / "tools" / "fuzz_run.py")
    fr = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(fr)
    res = fr.run_target(target, FUZZ_TEST_S, workdir=tmp_path)
    assert res["rc"] == 0 and res["findings"] == [], res
    assert res["execs"] > 1000 and res["coverage"] > 100
