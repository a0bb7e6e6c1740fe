#!/usr/bin/env python3
"""Checks one linked Cortex-M image and writes its size report. Standard library only (it
runs from make, before the virtual environment exists).

Checks (any failure exits 1 and names the offending symbol, so the build fails):
  * no floating-point helper is linked: no symbol __aeabi_f* / __aeabi_d* (nor the generic
    __addsf3-style names gcc would use for them);
  * no heap: no malloc, free, calloc, realloc, _sbrk (and no printf family: output goes
    through semihosting calls);
  * no FPU instruction anywhere in the image (the M4 build keeps the FPU off);
  * the step function reaches no 64-bit division routine (__aeabi_ldivmod, __aeabi_uldivmod,
    __divdi3, ...) through any chain of direct calls or tail calls in the disassembly, and it
    makes no indirect call (which would make that proof impossible).

Size report (JSON): flash and RAM of the image; the controller's flash (the .ctrl output
section: core objects + the libgcc helpers they pull in, see sections.ld), with a per-symbol
breakdown; the worst stack depth of the step function and of every controller entry point,
from gcc's -fstack-usage (.su files) along the call graph; the size of the state object.

usage: check_image.py ELF --step FN --api FN[,FN...] --state-symbol SYM [--config-symbol SYM]
                      --su FILE...
                      [--nm NM] [--objdump OBJDUMP] --json OUT
"""

from __future__ import annotations

import argparse
import json
import pathlib
import re
import subprocess
import sys

FLOAT_HELPER = re.compile(r"^(__aeabi_[fd]\w*|__(add|sub|mul|div|neg|cmp|eq|ne|lt|le|gt|ge|unord)[sdt]f[23]"
                          r"|__(fix|fixuns|float|floatun|extend|trunc)\w*[sdt]f\w*)$")
HEAP = {"malloc", "free", "calloc", "realloc", "_malloc_r", "_free_r", "_sbrk", "sbrk",
        "printf", "sprintf", "snprintf", "vprintf", "vsnprintf", "puts", "_printf_r"}
DIV64 = {"__aeabi_ldivmod", "__aeabi_uldivmod", "__divdi3", "__udivdi3", "__moddi3",
         "__umoddi3", "__udivmoddi4", "__divmoddi4", "__gnu_ldivmod_helper", "__gnu_uldivmod_helper"}
DIV32 = {"__aeabi_idiv", "__aeabi_uidiv", "__aeabi_idivmod", "__aeabi_uidivmod",
         "__divsi3", "__udivsi3", "__modsi3", "__umodsi3"}

FUNC_HDR = re.compile(r"^([0-9a-f]+) <([^>]+)>:$")
BRANCH = re.compile(r"bl|b|cbz|cbnz|b(eq|ne|cs|cc|hs|lo|mi|pl|vs|vc|hi|ls|ge|lt|gt|le|al)")
TARGET = re.compile(r"\b([0-9a-f]+) <([^>+]+)(\+0x[0-9a-f]+)?>")


def run(cmd: list[str]) -> str:
    return subprocess.run(cmd, check=True, capture_output=True, text=True).stdout


def symbols(nm: str, elf: str) -> dict[str, tuple[int, int, str]]:
    """name -> (address, size, type) for every symbol (defined or not)."""
    out: dict[str, tuple[int, int, str]] = {}
    for line in run([nm, "-S", elf]).splitlines():
        parts = line.split()
        if len(parts) == 4:
            out[parts[3]] = (int(parts[0], 16), int(parts[1], 16), parts[2])
        elif len(parts) == 3:
            out[parts[2]] = (int(parts[0], 16), 0, parts[1])
        elif len(parts) == 2:
            out[parts[1]] = (0, 0, parts[0])
    return out


def disassemble(objdump: str, elf: str) -> dict[str, list[tuple[str, str]]]:
    """function name -> list of (mnemonic, operands)."""
    funcs: dict[str, list[tuple[str, str]]] = {}
    cur: list[tuple[str, str]] | None = None
    for line in run([objdump, "-d", "--no-show-raw-insn", elf]).splitlines():
        m = FUNC_HDR.match(line)
        if m:
            cur = funcs.setdefault(m.group(2), [])
            continue
        if cur is None:
            continue
        m = re.match(r"^\s*[0-9a-f]+:\s+(\S+)\s*(.*)$", line)
        if m:
            cur.append((m.group(1), m.group(2)))
    return funcs


def fpu_instructions(objdump: str, elf: str) -> list[str]:
    found = []
    for line in run([objdump, "-d", "--no-show-raw-insn", elf]).splitlines():
        m = re.match(r"^\s*([0-9a-f]+):\s+(v[a-z0-9.]+)\s", line)
        if m:
            found.append(line.strip())
    return found


def call_graph(funcs: dict[str, list[tuple[str, str]]]) -> tuple[dict[str, set[str]], dict[str, bool]]:
    """Direct calls and tail calls (a branch to another function's entry) between functions;
    and which functions branch through a register (blx rN, bx rN other than lr, mov pc)."""
    graph: dict[str, set[str]] = {}
    indirect: dict[str, bool] = {}
    for name, insns in funcs.items():
        callees: set[str] = set()
        ind = False
        for mnem, ops in insns:
            base = mnem.split(".")[0]
            m = TARGET.search(ops)
            if BRANCH.fullmatch(base) and m:
                target, off = m.group(2), m.group(3)
                if target != name and (off is None or base == "bl"):
                    callees.add(target)
            elif base == "blx" or (base == "bx" and ops.strip() != "lr"):
                ind = True
            elif base == "mov" and ops.replace(" ", "").startswith("pc,"):
                ind = True
        graph[name] = callees
        indirect[name] = ind
    return graph, indirect


def reachable(graph: dict[str, set[str]], root: str) -> set[str]:
    seen, todo = set(), [root]
    while todo:
        f = todo.pop()
        if f in seen:
            continue
        seen.add(f)
        todo.extend(graph.get(f, ()))
    return seen


def stack_usage(files: list[pathlib.Path]) -> dict[str, tuple[int, str]]:
    """function -> (bytes, qualifier) from gcc's .su files."""
    out: dict[str, tuple[int, str]] = {}
    for su in files:
        for line in su.read_text().splitlines():
            parts = line.split("\t")
            if len(parts) == 3:
                func = parts[0].rsplit(":", 1)[-1]
                out[func] = (int(parts[1]), parts[2])
    return out


def frame_from_prologue(insns: list[tuple[str, str]]) -> int:
    """Frame size of a function without a .su entry (libgcc), from its prologue."""
    total = 0
    for mnem, ops in insns[:8]:
        base = mnem.split(".")[0]
        if base == "push" or (base == "stmdb" and ops.startswith("sp!")):
            regs = re.search(r"\{([^}]*)\}", ops)
            if regs:
                n = 0
                for r in regs.group(1).split(","):
                    r = r.strip()
                    if "-" in r:
                        a, b = r.split("-")
                        n += int(b.strip()[1:]) - int(a.strip()[1:]) + 1
                    elif r:
                        n += 1
                total += 4 * n
        elif base == "sub" and ops.startswith("sp,"):
            m = re.search(r"#(\d+)", ops)
            if m:
                total += int(m.group(1))
    return total


def worst_stack(root: str, graph: dict[str, set[str]], frame: dict[str, int]) -> tuple[int, list[str]]:
    """Deepest path from root (the call graph of this firmware has no recursion)."""
    memo: dict[str, tuple[int, list[str]]] = {}

    def visit(f: str, path: tuple[str, ...]) -> tuple[int, list[str]]:
        if f in path:
            raise SystemExit(f"check_image: recursion through {f}: stack depth unbounded")
        if f in memo:
            return memo[f]
        best, best_path = 0, []
        for c in graph.get(f, ()):
            d, p = visit(c, path + (f,))
            if d > best:
                best, best_path = d, p
        memo[f] = (frame.get(f, 0) + best, [f] + best_path)
        return memo[f]

    return visit(root, ())


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("elf")
    ap.add_argument("--step", required=True)
    ap.add_argument("--api", default="")
    ap.add_argument("--state-symbol", required=True)
    ap.add_argument("--config-symbol", default="")
    ap.add_argument("--su", nargs="+", required=True, help="the .su files of the controller objects")
    ap.add_argument("--target", default="")
    ap.add_argument("--nm", default="arm-none-eabi-nm")
    ap.add_argument("--objdump", default="arm-none-eabi-objdump")
    ap.add_argument("--json", required=True)
    a = ap.parse_args()

    errors: list[str] = []
    syms = symbols(a.nm, a.elf)
    floats = sorted(s for s in syms if FLOAT_HELPER.match(s))
    if floats:
        errors.append(f"floating-point helpers linked: {', '.join(floats)}")
    heap = sorted(s for s in syms if s in HEAP)
    if heap:
        errors.append(f"heap/stdio linked: {', '.join(heap)}")
    fpu = fpu_instructions(a.objdump, a.elf)
    if fpu:
        errors.append(f"FPU instructions in the image, first: {fpu[0]}")

    funcs = disassemble(a.objdump, a.elf)
    graph, indirect = call_graph(funcs)
    if a.step not in funcs:
        errors.append(f"step function {a.step} not found in {a.elf}")
        reach: set[str] = set()
    else:
        reach = reachable(graph, a.step)
        div64 = sorted(reach & DIV64)
        if div64:
            errors.append(f"{a.step} reaches 64-bit division: {', '.join(div64)}")
        # libgcc's ARMv6-M switch-table helpers branch back into their caller's own body.
        ind = sorted(f for f in reach if indirect.get(f) and not f.startswith("__gnu_thumb1_case_"))
        if ind:
            errors.append(f"{a.step} reaches indirect calls in {', '.join(ind)}: cannot prove no division")

    su = stack_usage([pathlib.Path(p) for p in a.su])
    frame: dict[str, int] = {}
    unbounded = []
    for f, insns in funcs.items():
        if f in su:
            frame[f] = su[f][0]
            if su[f][1] not in ("static", "bounded") and f in reach:
                unbounded.append(f)
        else:
            frame[f] = frame_from_prologue(insns)
    if unbounded:
        errors.append(f"dynamic stack in {', '.join(unbounded)}")

    api = [f for f in a.api.split(",") if f]
    stack = {}
    for f in [a.step] + api:
        if f in funcs:
            depth, path = worst_stack(f, graph, frame)
            stack[f] = {"bytes": depth, "path": path}

    sections = {}
    for line in run([a.objdump, "-h", a.elf]).splitlines():
        p = line.split()
        if len(p) >= 7 and p[0].isdigit():
            sections[p[1]] = int(p[2], 16)
    flash = sum(sections.get(s, 0) for s in (".vectors", ".ctrl", ".text", ".ARM.exidx", ".data"))
    ram = sum(sections.get(s, 0) for s in (".data", ".bss"))
    lo, hi = syms["__ctrl_start"][0], syms["__ctrl_end"][0]
    ctrl_syms = sorted(((n, v[1]) for n, v in syms.items()
                        if lo <= v[0] < hi and v[1] > 0 and v[2] in "tTrR"), key=lambda x: -x[1])
    state = syms.get(a.state_symbol)
    config = syms.get(a.config_symbol)
    report = {
        "target": a.target,
        "image": a.elf,
        "flash_bytes": flash,
        "ram_bytes": ram,
        "controller_flash_bytes": hi - lo,
        "controller_symbols": dict(ctrl_syms),
        # The code afsmc_step needs: the step and everything it calls (no configure-time code).
        "step_flash_bytes": sum(size for name, size in ctrl_syms if name in reach),
        "state_bytes": state[1] if state else None,
        "config_bytes": config[1] if config else None,
        "stack_bytes": stack.get(a.step, {}).get("bytes"),
        "stack_per_entry_point": stack,
        "su_files": a.su,
        "step_reaches": sorted(reach),
        "step_reaches_division_32bit": sorted(reach & DIV32),
        "checks": {"errors": errors, "passed": not errors},
    }
    pathlib.Path(a.json).write_text(json.dumps(report, indent=2) + "\n")
    if errors:
        for e in errors:
            print(f"check_image: {a.elf}: FAIL: {e}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
