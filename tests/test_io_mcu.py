"""The sensor-mode modules on Cortex-M4 and M0+: the self-test image (firmware/mcu/
io_selftest.c: the datasheet example, the PROM CRC, 20 s of sensor words through the
compensation, the estimator and the thrust map) passes under QEMU on both, and gives the same
hash of every output word as the host build (bit-exact); the images link no float helper,
no heap and no FPU instruction, and no per-step function reaches a 64-bit division
(firmware/mcu/check_image.py, run by the build for each of them)."""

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
    want = [f"build/{t}/io_selftest.json" for t in TARGETS] + ["build/host/io_selftest"]
    subprocess.run(["make", "-s", *want], cwd=ROOT, check=True)
    return {t: ROOT / "build" / t / "io_selftest.elf" for t in TARGETS}


def _hash(text: str) -> str:
    m = re.search(r"io-mcu: OK hash (\d+)", text)
    assert m, text
    return m.group(1)


def test_io_self_test_passes_on_m4_and_m0plus_bit_exact_with_the_host(images):
    host = subprocess.run([str(ROOT / "build/host/io_selftest")], capture_output=True, text=True)
    assert host.returncode == 0, host.stdout
    want = _hash(host.stdout)
    for target, machine in TARGETS.items():
        r = subprocess.run(["qemu-system-arm", "-M", machine, "-nographic", "-monitor", "none",
                            "-serial", "none", "-semihosting-config", "enable=on,target=native",
                            "-kernel", str(images[target])], capture_output=True, text=True, timeout=120)
        assert r.returncode == 0, r.stdout + r.stderr
        assert _hash(r.stdout + r.stderr) == want, target


def test_io_images_have_no_float_helper_heap_or_fpu_instruction(images):
    float_sym = re.compile(r"\b(__aeabi_[fd]\w*|__\w*[sd]f[23]|__(fix|float)\w*[sd]f\w*)\b")
    for target in TARGETS:
        report = json.loads((ROOT / "build" / target / "io_selftest.json").read_text())
        assert report["checks"]["passed"], report["checks"]["errors"]
        nm = subprocess.run(["arm-none-eabi-nm", str(images[target])], capture_output=True,
                            text=True, check=True).stdout
        assert not float_sym.findall(nm)
        assert not re.search(r"\b(malloc|free|_sbrk)\b", nm)
        assert "est_step" in report["step_reaches"]
        assert not [f for f in report["step_reaches"] if "div" in f and "64" in f or f.endswith("ldivmod")]
