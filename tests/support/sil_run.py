"""`afsmc sil` over MAVLink/UDP as a user runs it (a process, no VM), for the fault tests."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def mavlink_sil(out: Path, scenario: str, *args: str, duration: str, ok: bool = True) -> dict:
    """metrics.json of the run; with ok=False the run must fail, and its stderr is returned."""
    r = subprocess.run([sys.executable, "-m", "afsmc.cli", "sil", scenario, "--transport",
                        "mavlink-udp", "--duration", duration, "--no-figures", "--out", str(out),
                        *args], cwd=ROOT, capture_output=True, text=True, timeout=300)
    if not ok:
        assert r.returncode != 0
        return {"stderr": r.stderr}
    assert r.returncode == 0, r.stderr[-2000:] + r.stdout[-2000:]
    return json.loads((out / "metrics.json").read_text())
