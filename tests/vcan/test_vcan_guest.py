"""Where the vcan group runs in the QEMU VM: the guest's CPU is afsmc.vm.GUEST_CPU, without the
AVX masked loads that QEMU's TCG emulates unsafely (see tests/test_vm_guest_cpu.py). User-mode
Linux runs code on the host's own CPU, AVX included, natively: nothing is emulated there."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from afsmc import vm


def test_the_guest_cpu_advertises_no_avx_avx2_or_fma():
    if not vm.in_vm():
        pytest.skip("running natively (this kernel has SocketCAN): no guest CPU to check")
    if os.environ.get("AFSMC_VM_BACKEND") == "uml":
        pytest.skip("the VM is User-mode Linux: the host's own CPU, no TCG (AFSMC_VM=qemu checks this)")
    flags = set()
    for line in Path("/proc/cpuinfo").read_text().splitlines():
        if line.startswith("flags"):
            flags |= set(line.split(":", 1)[1].split())
    assert flags, "no flags line in /proc/cpuinfo"
    assert not flags & {"avx", "avx2", "fma"}, sorted(flags & {"avx", "avx2", "fma"})
