"""The instruction counter of `make bench-mcu` (firmware/mcu/bench.py) counts exactly the
instructions executed inside afsmc_step and its callees: checked on a tiny image whose step
is branch-free, so the right answer is the length of its disassembly."""

from __future__ import annotations

import importlib.util
import re
import shutil
import struct
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
MCU = ROOT / "firmware" / "mcu"

pytestmark = pytest.mark.skipif(
    shutil.which("qemu-system-arm") is None or shutil.which("arm-none-eabi-gcc") is None,
    reason="qemu-system-arm or arm-none-eabi-gcc not installed (scripts/install-system-deps.sh)")

STEP = """
#include <stdint.h>
int32_t helper(int32_t x);
int32_t afsmc_step(int32_t a, int32_t b);
__attribute__((noinline)) int32_t helper(int32_t x) { return (x ^ 0x55) + (x >> 3); }
int32_t afsmc_step(int32_t a, int32_t b) { return helper(a * b + 1) - a; }
"""
MAIN = """
#include <stdint.h>
int32_t afsmc_step(int32_t a, int32_t b);
int main(void);
volatile int32_t sink;
int main(void) { for (int32_t i = 0; i < 5; i++) { sink = afsmc_step(sink + i, 3); } return 0; }
"""


def load_bench():
    spec = importlib.util.spec_from_file_location("mcu_bench", MCU / "bench.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def insns(elf: Path, func: str) -> list[str]:
    out = subprocess.run(["arm-none-eabi-objdump", "-d", "--no-show-raw-insn", str(elf)],
                         check=True, capture_output=True, text=True).stdout
    body = re.search(rf"^[0-9a-f]+ <{func}>:\n(.*?)(?:\n\n|\Z)", out, re.S | re.M).group(1)
    return [line for line in body.splitlines()
            if re.match(r"^\s*[0-9a-f]+:\s+\S", line) and "nop" not in line]


@pytest.mark.parametrize("target,cpu", [("cortex-m3", "cortex-m3"), ("cortex-m0plus", "cortex-m0plus")])
def test_counter_counts_every_instruction_of_the_step_and_its_callee(tmp_path, target, cpu):
    (tmp_path / "core").mkdir()
    (tmp_path / "core" / "step.c").write_text(STEP)
    (tmp_path / "main.c").write_text(MAIN)
    flags = [f"-mcpu={cpu}", "-mthumb", "-mfloat-abi=soft", "-O2", "-ffreestanding",
             "-fno-tree-loop-distribute-patterns", f"-I{MCU}"]
    objs = []
    for src in (tmp_path / "core" / "step.c", tmp_path / "main.c", MCU / "startup.c", MCU / "semihost.c"):
        obj = src.with_suffix(".o") if src.parent.name == "core" else tmp_path / (src.stem + ".o")
        subprocess.run(["arm-none-eabi-gcc", *flags, "-c", str(src), "-o", str(obj)], check=True)
        objs.append(str(obj))
    elf = tmp_path / "t.elf"
    lds = "mem_microbit.ld" if cpu == "cortex-m0plus" else "mem_mps2.ld"
    subprocess.run(["arm-none-eabi-gcc", *flags, "-nostdlib", f"-L{MCU}", "-T", lds, *objs,
                    "-lgcc", "-o", str(elf)], check=True)
    vec = tmp_path / "five.vec"   # bench.py reads only the step count from the header
    vec.write_bytes(struct.pack("<4I", 0x56474641, 1, 19, 5))

    step, helper = insns(elf, "afsmc_step"), insns(elf, "helper")
    for body in (step, helper):
        # branch-free apart from the call and the return: every instruction runs once
        assert not [i for i in body if re.search(r"\sb(?:eq|ne|lt|gt|le|ge|cc|cs|hi|ls|mi|pl)?(?:\.[nw])?\s", i)]
    counts = load_bench().count_steps(target, elf, vec)
    assert len(step) + len(helper) >= 8
    assert counts == [len(step) + len(helper)] * 5, (counts, step, helper)
