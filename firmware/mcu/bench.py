#!/usr/bin/env python3
"""Cost of the AFSMC step on Cortex-M under QEMU: instructions per control step, controller
flash, state size, worst stack. Standard library only. Prints JSON on stdout:

  {"cortex-m4": {"instructions_per_step_mean": ..., "instructions_per_step_max": ...,
                 "controller_flash_bytes": ..., "state_bytes": ..., "stack_bytes": ...}, ...}

How instructions are counted: QEMU runs the golden-vector runner image with
`-singlestep -d exec,nochain -dfilter CTRL`, so it logs one line per executed instruction
whose address lies in the controller's code (the .ctrl section of sections.ld: the core
objects and the libgcc helpers they call). A step is every instruction from one entry into
afsmc_step to the next (so it includes every callee: fx_* helpers, __aeabi_lmul on ARMv6-M;
it excludes the caller's argument set-up and the `bl`). This is an exact count of executed
instructions (QEMU is not cycle-accurate: these are instructions, not cycles). The M0+
figure is measured on QEMU's microbit, a Cortex-M0 with the same instruction set.

The mean is over the first vector file (a closed-loop run of a paper scenario); the max is
over every vector file given (the paper run plus the edge cases: saturation and extreme
inputs), so it is the worst path seen, not only the typical one. Details go to stderr and,
with --details FILE, to a JSON file.

usage: bench.py --build build --vectors PAPER.vec [--vectors EDGE.vec ...] TARGET...
"""

from __future__ import annotations

import argparse
import json
import pathlib
import struct
import subprocess
import sys
import tempfile

MACHINE = {"cortex-m0plus": "microbit", "cortex-m3": "mps2-an385", "cortex-m4": "mps2-an386"}
ORDER = ("cortex-m4", "cortex-m3", "cortex-m0plus")


def nm_symbols(elf: pathlib.Path) -> dict[str, int]:
    out = subprocess.run(["arm-none-eabi-nm", str(elf)], check=True, capture_output=True,
                         text=True).stdout
    syms = {}
    for line in out.splitlines():
        p = line.split()
        if len(p) == 3:
            syms[p[2]] = int(p[0], 16)
    return syms


def vector_steps(path: pathlib.Path) -> int:
    magic, version, _, n = struct.unpack("<4I", path.read_bytes()[:16])
    if magic != 0x56474641 or version != 1:
        raise SystemExit(f"bench: {path}: not a golden vector file")
    return n


def trace_counts(cmd: list[str], step: int) -> tuple[list[int], str, int]:
    """Runs QEMU with `-singlestep -d exec` on stdout (one Trace line per instruction, the
    filter keeping only the functions measured) and counts the instructions from each entry
    of the function at address `step` to the next. Returns the counts, the console (stderr)
    and the exit status."""
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            bufsize=1 << 20)
    counts: list[int] = []
    cur = -1
    # Log line: "Trace 0: 0x7f.. [00800408/000000a8/00000110/ff000201] symbol"
    key = f"/{step:08x}/"
    assert proc.stdout is not None and proc.stderr is not None
    for line in proc.stdout:
        if not line.startswith("Trace"):
            continue
        if key in line:
            if cur >= 0:
                counts.append(cur)
            cur = 0
        if cur >= 0:
            cur += 1
    if cur >= 0:
        counts.append(cur)
    console = proc.stderr.read()
    return counts, console, proc.wait()


def count_steps(target: str, elf: pathlib.Path, vectors: pathlib.Path) -> list[int]:
    """Instructions executed by each afsmc_step call while the runner processes `vectors`."""
    syms = nm_symbols(elf)
    lo, hi, step = syms["__ctrl_start"], syms["__ctrl_end"], syms["afsmc_step"]
    with tempfile.TemporaryDirectory() as tmp:
        cmd = ["qemu-system-arm", "-M", MACHINE[target], "-nographic", "-monitor", "none",
               "-serial", "none", "-semihosting-config",
               f"enable=on,target=native,arg=runner,arg={vectors.resolve()},arg={tmp}/out.bin",
               "-kernel", str(elf), "-singlestep", "-d", "exec,nochain",
               "-dfilter", f"{lo:#x}..{hi - 1:#x}", "-D", "/dev/stdout"]
        counts, console, rc = trace_counts(cmd, step)
    if rc != 0:
        raise SystemExit(f"bench: {target}: runner exited with {rc} on {vectors}: {console}")
    expected = vector_steps(vectors)
    if len(counts) != expected:
        raise SystemExit(f"bench: {target}: counted {len(counts)} steps, expected {expected}")
    return counts


IO_PREFIXES = ("io_selftest_step", "io_selftest_mark", "sensor_mode_step", "ms5837_", "sh_", "est_", "thr_",
               "afsmc_", "fx_", "__aeabi_", "__mul", "__ashl", "__lshr", "__ashr", "__gnu_")


def trace_counts_by_entry(cmd: list[str], entries: dict[str, int], mark: int) -> tuple[dict[str, list[int]], str, int]:
    """As trace_counts, for several measured functions in one run: a count runs from an entry
    of one of `entries` (name -> address) to the next entry of any of them or of the marker
    function at `mark`, which ends a count without starting one. Returns the counts per name,
    the console and the exit status."""
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            bufsize=1 << 20)
    counts: dict[str, list[int]] = {name: [] for name in entries}
    keys = {f"/{addr:08x}/": name for name, addr in entries.items()}
    mark_key = f"/{mark:08x}/"
    cur_name: str | None = None
    cur = 0
    assert proc.stdout is not None and proc.stderr is not None
    for line in proc.stdout:
        if not line.startswith("Trace"):
            continue
        k = line[line.index("/"):line.index("/") + 10] if "/" in line else ""
        if k in keys or k == mark_key:
            if cur_name is not None:
                counts[cur_name].append(cur)
            cur_name = keys.get(k)
            cur = 0
        if cur_name is not None:
            cur += 1
    if cur_name is not None:
        counts[cur_name].append(cur)
    console = proc.stderr.read()
    return counts, console, proc.wait()


def function_ranges(elf: pathlib.Path, prefixes: tuple[str, ...]) -> list[tuple[int, int]]:
    """[start, end) of every function symbol whose name starts with one of the prefixes."""
    out = subprocess.run(["arm-none-eabi-nm", "-S", str(elf)], check=True, capture_output=True,
                         text=True).stdout
    ranges = []
    for line in out.splitlines():
        p = line.split()
        if len(p) == 4 and p[2] in "tT" and p[3].startswith(prefixes):
            a = int(p[0], 16) & ~1
            ranges.append((a, a + int(p[1], 16)))
    return sorted(ranges)


def count_io_steps(target: str, elf: pathlib.Path) -> tuple[list[int], list[int]]:
    """Sensor mode (issue 11): instructions of each io_selftest_step call in the io self-test
    image (firmware/mcu/io_selftest.c: MS5837 compensation and depth when a conversion ended,
    estimator, thrust map, and every helper they call), and of each sensor_mode_step call in
    the same image (the whole sensor-mode step: those modules, the sensor health checks
    sh_check and sh_lost, and afsmc_step, as the board runs them), counted as count_steps
    does, in one QEMU run."""
    syms = nm_symbols(elf)
    entries = {"io": syms["io_selftest_step"] & ~1, "whole": syms["sensor_mode_step"] & ~1}
    filt = ",".join(f"{a:#x}..{b - 1:#x}" for a, b in function_ranges(elf, IO_PREFIXES))
    cmd = ["qemu-system-arm", "-M", MACHINE[target], "-nographic", "-monitor", "none",
           "-serial", "none", "-semihosting-config", "enable=on,target=native",
           "-kernel", str(elf), "-singlestep", "-d", "exec,nochain", "-dfilter", filt,
           "-D", "/dev/stdout"]
    counts, console, rc = trace_counts_by_entry(cmd, entries, syms["io_selftest_mark"] & ~1)
    if rc != 0:
        raise SystemExit(f"bench: {target}: io self-test failed: {console}")
    for name in entries:
        if len(counts[name]) != 10000:
            raise SystemExit(f"bench: {target}: counted {len(counts[name])} {name} steps, expected 10000")
    return counts["io"], counts["whole"]


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--build", default="build")
    ap.add_argument("--vectors", action="append", required=True)
    ap.add_argument("--details")
    ap.add_argument("targets", nargs="+")
    a = ap.parse_args()
    build = pathlib.Path(a.build)
    result: dict[str, dict[str, float | int | None]] = {}
    details: dict[str, object] = {}
    for target in sorted(a.targets, key=lambda t: ORDER.index(t) if t in ORDER else 99):
        elf = build / target / "golden_runner.elf"
        size = json.loads((build / target / "size.json").read_text())
        per_file = {}
        for v in a.vectors:
            counts = count_steps(target, elf, pathlib.Path(v))
            worst = max(range(len(counts)), key=counts.__getitem__)
            per_file[pathlib.Path(v).name] = {
                "steps": len(counts), "mean": sum(counts) / len(counts),
                "min": min(counts), "max": counts[worst], "worst_step_index": worst}
        first = per_file[pathlib.Path(a.vectors[0]).name]
        result[target] = {
            "instructions_per_step_mean": round(first["mean"], 1),
            "instructions_per_step_max": max(f["max"] for f in per_file.values()),
            "controller_flash_bytes": size["controller_flash_bytes"],
            "state_bytes": size["state_bytes"],
            "stack_bytes": size["stack_bytes"],
        }
        details[target] = {"vectors": per_file, "step_flash_bytes": size["step_flash_bytes"],
                           "config_bytes": size["config_bytes"],
                           "image_flash_bytes": size["flash_bytes"],
                           "stack_path": size["stack_per_entry_point"]["afsmc_step"]["path"]}
        io_elf = build / target / "io_selftest.elf"
        if io_elf.exists():
            io, whole = count_io_steps(target, io_elf)
            with_baro = io[0::10]            # a conversion ends every 10th step (50 Hz)
            whole_baro = whole[0::10]
            result[target].update({
                "sensor_io_instructions_per_step_mean": round(sum(io) / len(io), 1),
                "sensor_io_instructions_per_step_max": max(io),
                "sensor_io_instructions_conversion_step_mean": round(sum(with_baro) / len(with_baro), 1),
                # the whole sensor-mode step, traced in one image (io_selftest.c's
                # sensor_mode_step: driver, health checks, estimator, afsmc_step, thrust map)
                "sensor_mode_step_instructions_mean": round(sum(whole) / len(whole), 1),
                "sensor_mode_step_instructions_max": max(whole),
                "sensor_mode_step_instructions_conversion_step_mean": round(sum(whole_baro) / len(whole_baro), 1),
            })
            print(f"bench-mcu: {target} io_selftest: 10000 steps, mean {sum(io) / len(io):.1f}, "
                  f"max {max(io)} instructions (compensation, depth, estimator, thrust map)",
                  file=sys.stderr)
            print(f"bench-mcu: {target} sensor_mode_step: 10000 steps, mean {sum(whole) / len(whole):.1f}, "
                  f"max {max(whole)}, with a conversion {sum(whole_baro) / len(whole_baro):.1f} instructions "
                  f"(the whole step: driver, health checks, estimator, AFSMC, thrust map, in one image)", file=sys.stderr)
        for name, f in per_file.items():
            print(f"bench-mcu: {target} {name}: {f['steps']} steps, mean {f['mean']:.1f}, "
                  f"min {f['min']}, max {f['max']} (step {f['worst_step_index']}) instructions",
                  file=sys.stderr)
    if a.details:
        pathlib.Path(a.details).write_text(json.dumps({"bench": result, "details": details},
                                                      indent=2) + "\n")
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
