"""`afsmc sil CASE CASE ...` (what `make sil` runs): every case runs even when one fails, each
into its own folder, and the command ends with one table and an exit status that says whether
every case passed. Over MAVLink/UDP, which works on every kernel (no VM)."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BUNDLED = ROOT / "host" / "afsmc" / "scenarios" / "paper-known.toml"


@pytest.fixture(scope="module")
def built():
    subprocess.run(["make", "-s", "build/host/thruster-board", "mavlink-python"], cwd=ROOT, check=True)


def _sil(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "afsmc.cli", "sil", *args, "--transport",
                           "mavlink-udp", "--duration", "0.5", "--no-figures"],
                          cwd=ROOT, capture_output=True, text=True, timeout=300)


def _table_row(stdout: str, case: str) -> list[str]:
    rows = [re.split(r"\s{2,}", line.strip()) for line in stdout.splitlines()
            if line.startswith(case + " ")]
    assert len(rows) == 1, stdout
    return rows[0]


def test_a_failing_case_does_not_stop_the_next_and_the_exit_status_says_so(built, tmp_path):
    # the firmware implements only the sat boundary layer: this case is refused at configure time
    tanh = tmp_path / "tanh.toml"
    tanh.write_text(BUNDLED.read_text().replace('smoothing = "sat"', 'smoothing = "tanh"')
                    .replace('name = "paper-known"', 'name = "tanh-case"'))
    out = tmp_path / "out"
    r = _sil(str(tanh), "paper-known", "--out", str(out))
    assert r.returncode == 1, r.stdout + r.stderr
    assert "afsmc: error: tanh-case: controller.smoothing" in r.stderr
    # the case after the failing one ran and wrote its results
    m = json.loads((out / "paper-known" / "metrics.json").read_text())
    assert m["transport"] == "mavlink-udp" and m["control_steps"] == 250
    assert not (out / "tanh-case" / "metrics.json").exists()
    ok = _table_row(r.stdout, "paper-known")
    assert ok[1] == "mavlink-udp" and ok[-2:] == ["yes", "ok"], ok
    assert float(ok[2]) == pytest.approx(m["rms_error_m"] * 1e3, abs=5e-4)
    bad = _table_row(r.stdout, "tanh-case")
    assert bad[-1].startswith("FAILED: controller.smoothing"), bad
    assert f"results in {out.resolve()}/" in r.stdout


def test_all_cases_passing_exit_0_with_digests_equal_to_in_process(built, tmp_path):
    r = _sil("paper-known", "paper-uncertain", "--out", str(tmp_path))
    assert r.returncode == 0, r.stdout + r.stderr
    for case in ("paper-known", "paper-uncertain"):
        row = _table_row(r.stdout, case)
        assert row[-2:] == ["yes", "ok"], row
    # the reference digests were computed in process, and the progress said so
    assert "paper-known fixed in process (reference digest)" in r.stderr


def test_a_case_named_twice_is_refused_before_anything_runs(built, tmp_path):
    r = _sil("paper-known", "paper-known", "--out", str(tmp_path))
    assert r.returncode == 2 and "the same scenario twice" in r.stderr, r.stderr
    assert not any(tmp_path.iterdir())
