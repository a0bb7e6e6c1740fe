"""The MAVLink board links and runs on Cortex-M4 and M0+: the self-test image (board layer,
core, MAVLink adapter, link layer, signing, float-free conversions) passes all its checks under
QEMU on both, gives the same thrust words on both, and contains no floating-point helper,
no heap and no FPU instruction (firmware/mcu/check_image.py, the mcu engineer's checker)."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TARGETS = {"cortex-m4": "mps2-an386", "cortex-m0plus": "microbit"}


@pytest.fixture(scope="module")
def images():
    if shutil.which("arm-none-eabi-gcc") is None or shutil.which("qemu-system-arm") is None:
        pytest.skip("arm-none-eabi-gcc or qemu-system-arm missing (scripts/install-system-deps.sh)")
    want = [f"build/{t}/mavlink_board.json" for t in TARGETS]
    subprocess.run(["make", "-s", *want], cwd=ROOT, check=True)
    return {t: ROOT / "build" / t / "mavlink_board.elf" for t in TARGETS}


def _run(elf: Path, machine: str) -> subprocess.CompletedProcess:
    return subprocess.run(["qemu-system-arm", "-M", machine, "-nographic", "-monitor", "none",
                           "-serial", "none", "-semihosting-config", "enable=on,target=native",
                           "-kernel", str(elf)], capture_output=True, text=True, timeout=120)


def test_mavlink_board_self_test_passes_on_m4_and_m0plus_with_the_same_thrust(images):
    hashes = {}
    for target, machine in TARGETS.items():
        r = _run(images[target], machine)
        assert r.returncode == 0, r.stdout + r.stderr
        out = r.stdout + r.stderr  # semihosting console output
        assert "mavlink-mcu: OK" in out
        hashes[target] = re.search(r"thrust hash (\d+)", out).group(1)
    assert len(set(hashes.values())) == 1, hashes


def test_mavlink_board_images_have_no_float_helper_heap_or_fpu_instruction(images):
    float_sym = re.compile(r"\b(__aeabi_[fd]\w*|__\w*[sd]f[23]|__(fix|float)\w*[sd]f\w*)\b")
    for target in TARGETS:
        report = json.loads((ROOT / "build" / target / "mavlink_board.json").read_text())
        assert report["checks"]["passed"], report["checks"]["errors"]
        nm = subprocess.run(["arm-none-eabi-nm", str(images[target])], capture_output=True,
                            text=True, check=True).stdout
        assert not float_sym.findall(nm)
        assert not re.search(r"\b(malloc|free|_sbrk)\b", nm)
        assert report["flash_bytes"] < 32 * 1024
