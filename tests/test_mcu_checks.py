"""The link checks of the Cortex-M images: no floating-point helper, no heap, no FPU
instruction, no 64-bit division reachable from afsmc_step; and the checker itself (it must
reject images that break each rule, and pass a clean one)."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BUILD = ROOT / "build"
MCU = ROOT / "firmware" / "mcu"
TARGETS = ("cortex-m0plus", "cortex-m3", "cortex-m4")

pytestmark = pytest.mark.skipif(shutil.which("arm-none-eabi-gcc") is None,
                                reason="arm-none-eabi-gcc not installed (scripts/install-system-deps.sh)")


@pytest.fixture(scope="module")
def reports() -> dict[str, dict]:
    proc = subprocess.run(["make", "-s", "-C", str(ROOT)] + [f"build/{t}/size.json" for t in TARGETS],
                          capture_output=True, text=True)
    # A failed link check fails make: its message names the offending symbol.
    assert proc.returncode == 0, f"make failed:\n{proc.stdout[-3000:]}{proc.stderr[-3000:]}"
    return {t: json.loads((BUILD / t / "size.json").read_text()) for t in TARGETS}


def nm(elf: Path) -> set[str]:
    out = subprocess.run(["arm-none-eabi-nm", str(elf)], check=True, capture_output=True,
                         text=True).stdout
    return {line.split()[-1] for line in out.splitlines() if line.strip()}


@pytest.mark.parametrize("target", TARGETS)
def test_image_links_no_float_helper_and_no_heap(reports, target):
    assert reports[target]["checks"] == {"errors": [], "passed": True}
    syms = nm(BUILD / target / "golden_runner.elf")
    assert not {s for s in syms if re.match(r"__aeabi_[fd]", s)}
    assert not syms & {"malloc", "free", "calloc", "realloc", "_sbrk", "printf"}
    assert "afsmc_step" in syms and "afsmc_configure" in syms


@pytest.mark.parametrize("target", TARGETS)
def test_step_reaches_no_64bit_division(reports, target):
    reach = set(reports[target]["step_reaches"])
    assert "afsmc_step" in reach
    assert not reach & {"__aeabi_ldivmod", "__aeabi_uldivmod", "__divdi3", "__udivdi3",
                        "__moddi3", "__umoddi3", "__udivmoddi4"}


@pytest.mark.parametrize("target", TARGETS)
def test_size_report_gives_flash_ram_stack_and_state(reports, target):
    r = reports[target]
    assert 0 < r["step_flash_bytes"] <= r["controller_flash_bytes"] < r["flash_bytes"]
    # The state and config objects in the image have the host's sizes (same layout).
    import ctypes
    from afsmc.firmware import lib
    assert r["state_bytes"] == ctypes.sizeof(lib.State)
    assert r["config_bytes"] == ctypes.sizeof(lib.Config)
    su = {}
    for f in r["su_files"]:
        for line in (ROOT / f).read_text().splitlines():
            name, size, _ = line.split("\t")
            su[name.rsplit(":", 1)[-1]] = int(size)
    # The worst path starts with afsmc_step's own frame and adds its deepest callee chain.
    path = r["stack_per_entry_point"]["afsmc_step"]["path"]
    assert path[0] == "afsmc_step"
    assert r["stack_bytes"] >= su["afsmc_step"]
    assert r["stack_bytes"] >= sum(su.get(f, 0) for f in path)
    assert all(f in r["step_reaches"] for f in path)


# --- the checker against images that break the rules -------------------------------------

CLEAN = """
#include <stdint.h>
int32_t afsmc_step(int32_t a, int32_t b);
int32_t afsmc_step(int32_t a, int32_t b) { return (int32_t)(((int64_t)a * b) >> 16); }
"""
DIV64_VIA_HELPER = """
#include <stdint.h>
int64_t helper(int64_t a, int64_t b);
int32_t afsmc_step(int32_t a, int32_t b);
__attribute__((noinline)) int64_t helper(int64_t a, int64_t b) { return a / b; }
int32_t afsmc_step(int32_t a, int32_t b) { return (int32_t)helper(a, (int64_t)b + 3); }
"""
FLOAT = """
#include <stdint.h>
int32_t afsmc_step(int32_t a, int32_t b);
int32_t afsmc_step(int32_t a, int32_t b) { volatile float f = (float)a; return (int32_t)(f * (float)b); }
"""
HEAP = """
#include <stddef.h>
#include <stdint.h>
void *malloc(size_t n);
static unsigned char pool[64];
void *malloc(size_t n) { return n <= sizeof pool ? pool : NULL; }
int32_t afsmc_step(int32_t a, int32_t b);
int32_t afsmc_step(int32_t a, int32_t b) { unsigned char *p = malloc(4); p[0] = (unsigned char)a; return p[0] + b; }
"""
INDIRECT = """
#include <stdint.h>
typedef int32_t (*op_fn)(int32_t);
int32_t neg(int32_t x);
int32_t afsmc_step(int32_t a, int32_t b);
int32_t neg(int32_t x) { return -x; }
volatile op_fn op = neg;
int32_t afsmc_step(int32_t a, int32_t b) { return op(a) + b; }
"""
MAIN = """
#include <stdint.h>
int32_t afsmc_step(int32_t a, int32_t b);
int main(void);
volatile int32_t sink;
int32_t afsmc_golden_state[4];
int main(void) { sink = afsmc_step(sink, 7); return 0; }
"""


def build_and_check(tmp: Path, core_src: str, cpu: str = "cortex-m3",
                    float_abi: tuple[str, ...] = ("-mfloat-abi=soft",)) -> subprocess.CompletedProcess:
    (tmp / "core").mkdir()
    (tmp / "core" / "step.c").write_text(core_src)
    (tmp / "main.c").write_text(MAIN)
    flags = [f"-mcpu={cpu}", "-mthumb", *float_abi, "-O2", "-ffreestanding",
             "-fno-tree-loop-distribute-patterns", "-fstack-usage", f"-I{MCU}"]
    objs = []
    for src in (tmp / "core" / "step.c", tmp / "main.c", MCU / "startup.c", MCU / "semihost.c"):
        obj = (tmp / "core" / "step.o") if src.parent.name == "core" else tmp / (src.stem + ".o")
        subprocess.run(["arm-none-eabi-gcc", *flags, "-c", str(src), "-o", str(obj)], check=True,
                       cwd=tmp)
        objs.append(str(obj))
    elf = tmp / "t.elf"
    subprocess.run(["arm-none-eabi-gcc", *flags, "-nostdlib", f"-L{MCU}", "-T", "mem_mps2.ld",
                    *objs, "-lgcc", "-o", str(elf)], check=True, cwd=tmp)
    return subprocess.run(["python3", str(MCU / "check_image.py"), str(elf), "--step", "afsmc_step",
                           "--state-symbol", "afsmc_golden_state", "--su", str(tmp / "core" / "step.su"),
                           "--json", str(tmp / "size.json")], capture_output=True, text=True)


def test_checker_passes_a_clean_image(tmp_path):
    r = build_and_check(tmp_path, CLEAN)
    assert r.returncode == 0, r.stderr
    report = json.loads((tmp_path / "size.json").read_text())
    assert report["state_bytes"] == 16 and report["checks"]["passed"]


def test_checker_fails_on_64bit_division_reached_through_a_helper(tmp_path):
    r = build_and_check(tmp_path, DIV64_VIA_HELPER)
    assert r.returncode == 1
    assert "afsmc_step reaches 64-bit division: __aeabi_ldivmod" in r.stderr


def test_checker_fails_on_a_float_helper(tmp_path):
    r = build_and_check(tmp_path, FLOAT, cpu="cortex-m0plus")
    assert r.returncode == 1
    assert re.search(r"floating-point helpers linked: .*__aeabi_f", r.stderr), r.stderr


def test_checker_fails_on_fpu_instructions(tmp_path):
    r = build_and_check(tmp_path, FLOAT, cpu="cortex-m4",
                        float_abi=("-mfloat-abi=hard", "-mfpu=fpv4-sp-d16"))
    assert r.returncode == 1
    assert "FPU instructions in the image" in r.stderr


def test_checker_fails_on_malloc(tmp_path):
    r = build_and_check(tmp_path, HEAP)
    assert r.returncode == 1
    assert "heap/stdio linked: malloc" in r.stderr


def test_checker_fails_on_an_indirect_call_it_cannot_follow(tmp_path):
    r = build_and_check(tmp_path, INDIRECT)
    assert r.returncode == 1
    assert "indirect calls" in r.stderr
