"""The vcan VM's guest CPU (afsmc.vm.GUEST_CPU) and the crash it prevents.

Issue 8: `afsmc sil` inside the VM died with SIGSEGV after writing its figures, now and then.
Cause: QEMU 7.2's TCG emulates the AVX masked loads by reading every lane, so a masked-off lane
on an unmapped page faults (a real CPU suppresses that fault). numpy's AVX2 loops of np.exp and
np.log read an array's tail with those loads, so an array that ends just before an unmapped
page crashed the interpreter. qemu-user runs the same TCG code as the VM, in one process, in
seconds: these tests put the array at a page's end there, under "max" and under GUEST_CPU."""

from __future__ import annotations

import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from afsmc import vm

QEMU_USER = shutil.which("qemu-x86_64")
needs_qemu_user = pytest.mark.skipif(
    QEMU_USER is None, reason="qemu-x86_64 (Debian package qemu-user) is not installed: "
                              "scripts/install-system-deps.sh installs it")

# numpy on an array whose last element is the last word before a PROT_NONE page
TAIL_AT_PAGE_END = textwrap.dedent("""
    import ctypes, mmap, sys
    import numpy as np
    pg = mmap.PAGESIZE
    buf = mmap.mmap(-1, 2 * pg)
    addr = ctypes.addressof(ctypes.c_char.from_buffer(buf))
    assert ctypes.CDLL(None).mprotect(ctypes.c_void_p(addr + pg), pg, 0) == 0
    for n in (1, 3, 5, 7):
        for dt, size in ((np.float32, 4), (np.float64, 8)):
            a = np.frombuffer(buf, dtype=dt, count=n, offset=pg - size * n)
            np.exp(a); np.log(a + 1)
    print("tail loads ok")
""")


def _under_tcg(cpu: str, tmp_path: Path) -> subprocess.CompletedProcess:
    script = tmp_path / "tail.py"
    script.write_text(TAIL_AT_PAGE_END)
    return subprocess.run([QEMU_USER, "-cpu", cpu, sys.executable, str(script)],
                          capture_output=True, text=True, timeout=300)


def test_numpy_tail_loads_at_a_page_end_are_safe_natively(tmp_path):
    script = tmp_path / "tail.py"
    script.write_text(TAIL_AT_PAGE_END)
    r = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and "tail loads ok" in r.stdout, r.stderr


@needs_qemu_user
def test_numpy_tail_loads_at_a_page_end_survive_the_guest_cpu_under_tcg(tmp_path):
    r = _under_tcg(vm.GUEST_CPU, tmp_path)
    assert r.returncode == 0 and "tail loads ok" in r.stdout, (r.returncode, r.stderr[-2000:])


@needs_qemu_user
def test_the_guest_cpu_model_is_needed_where_tcg_faults_on_masked_lanes(tmp_path):
    """Under QEMU's plain "max" this QEMU either faults (the bug GUEST_CPU works around) or,
    once fixed upstream, passes; either way the outcome is reported, and a crash is SIGSEGV."""
    r = _under_tcg("max", tmp_path)
    if r.returncode == 0:
        pytest.skip("this QEMU's TCG no longer faults on masked-off AVX lanes: GUEST_CPU is "
                    "no longer needed on it")
    assert r.returncode in (-11, 139) or "Segmentation fault" in r.stderr, (r.returncode, r.stderr)


def test_the_vm_is_booted_with_the_guest_cpu_model_last(tmp_path):
    """vng passes its own `-cpu max`; QEMU takes the last -cpu, so ours must come after it."""
    cmd = vm.vng_command(tmp_path / "guest.sh", [tmp_path])
    assert f"--qemu-opts=-cpu {vm.GUEST_CPU}" in cmd
    for feature in ("avx", "avx2", "fma"):
        assert f"{feature}=off" in vm.GUEST_CPU.split(",")
