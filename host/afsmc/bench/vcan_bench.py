"""`make bench-vcan`: the SIL real-time factor over SocketCAN and where the time goes.

    python -m afsmc.bench.vcan_bench [--duration S] [--realtime-duration S] [--out DIR]

Runs where vcan0 exists (make bench-vcan puts it in the VM on kernels without SocketCAN):
lockstep paper-known for --duration simulated seconds, timing each step's parts on the host
(encode + send of the three frames and their log lines; waiting for THRUST + telemetry, which
covers the kernel, the board process and the decode; the plant and the loop), counting the
context switches of both processes per step and measuring what one system call costs here (in
User-mode Linux every system call and every switch between the host's and the board's process
goes through the UML kernel: they, not the Python, set the pace), then a realtime run of
--realtime-duration seconds for the board's timer figures. Prints a table; writes bench.json."""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

from afsmc import vm
from afsmc.firmware import convert
from afsmc.scenario import load_scenario
from afsmc.sim import run_closed_loop
from afsmc.transport.base import (REALTIME_TELEMETRY_EVERY, LinkController, configure_and_arm,
                                  find_board_binary, lockstep_scheduling, start_board,
                                  telemetry_divider)
from afsmc.params import board_params_from_raw
from afsmc.transport.vcan import VcanLink


class TimedLink(VcanLink):
    def __init__(self, *a, **kw) -> None:
        super().__init__(*a, **kw)
        self.t_send = 0.0
        self.t_reply = 0.0

    def send_sample(self, sample) -> None:
        t = time.perf_counter()
        super().send_sample(sample)
        self.t_send += time.perf_counter() - t

    def recv_reply(self, timeout_s):
        t = time.perf_counter()
        r = super().recv_reply(timeout_s)
        self.t_reply += time.perf_counter() - t
        return r


def _switches(pid: int | str) -> int:
    """Voluntary + involuntary context switches of a process so far (/proc/PID/status)."""
    n = 0
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if "ctxt_switches:" in line:
            n += int(line.split()[-1])
    return n


def syscall_us(calls: int = 5000) -> float:
    """What one trivial system call costs here (getppid: no vDSO shortcut), in us."""
    t = time.perf_counter()
    for _ in range(calls):
        os.getppid()
    return (time.perf_counter() - t) / calls * 1e6


def run(mode: str, duration: float, out: Path, batch: bool = False) -> dict:
    """One run; batch: inside lockstep_scheduling as `afsmc sil` runs lockstep (SCHED_BATCH in
    the VM, one CPU natively)."""
    if batch:
        with lockstep_scheduling(pin_cpu=not vm.in_vm(), batch=vm.in_vm()):
            return run(mode, duration, out)
    scenario = load_scenario("paper-known", [], duration)
    values = board_params_from_raw(convert.to_raw_params(scenario.controller,
                                                         scenario.sim.control_rate_hz))
    if mode == "realtime":
        values[telemetry_divider()] = REALTIME_TELEMETRY_EVERY
    out.mkdir(parents=True, exist_ok=True)
    link = TimedLink("vcan0", log_path=out / f"bus-{mode}.log")
    proc = start_board(link, find_board_binary(), mode)
    try:
        configure_and_arm(link, values)
        ctrl = LinkController(link, mode, control_dt_s=scenario.sim.control_dt_s)
        sw0 = _switches("self"), _switches(proc.proc.pid)
        t0 = time.perf_counter()
        trace = run_closed_loop(scenario, ctrl)
        wall = time.perf_counter() - t0
        sw = _switches("self") - sw0[0], _switches(proc.proc.pid) - sw0[1]
        link.command("DISARM", 5.0)
        link.drain()
        rep = link.report(5.0)
    finally:
        link.close()
        proc.stop()
    n = len(trace.u_raw)
    return {"mode": mode, "duration_s": duration, "steps": n, "wall_s": wall,
            "realtime_factor": duration / wall, "step_us": wall / n * 1e6,
            "send_us": link.t_send / n * 1e6, "reply_us": link.t_reply / n * 1e6,
            "plant_loop_us": (wall - link.t_send - link.t_reply) / n * 1e6,
            "host_switches_per_step": sw[0] / n, "board_switches_per_step": sw[1] / n,
            "late_replies": ctrl.late_replies, "timing": rep.timing,
            "drops": {k: v for k, v in rep.counters.items() if k.startswith("drop_")}}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m afsmc.bench.vcan_bench", description=__doc__)
    p.add_argument("--duration", type=float, default=20.0)
    p.add_argument("--realtime-duration", type=float, default=10.0)
    p.add_argument("--out", type=Path, default=Path("build/bench-vcan"))
    args = p.parse_args(argv)
    vm.ensure_native_vcan("vcan0")
    backend = os.environ.get("AFSMC_VM_BACKEND", "qemu")
    where = (("inside the VM (User-mode Linux)" if backend == "uml" else "inside the VM (QEMU, TCG)")
             if vm.in_vm() else "native")
    sys_us = syscall_us()
    normal = run("lockstep", args.duration, args.out)
    lock = run("lockstep", args.duration, args.out, batch=True)
    rt = run("realtime", args.realtime_duration, args.out)
    print(f"SIL over SocketCAN vcan0, {where}, paper-known, 500 Hz control, 1 kHz plant")
    print(f"lockstep, as afsmc sil runs it ({'SCHED_BATCH' if vm.in_vm() else 'one CPU'}): "
          f"{lock['steps']} steps in {lock['wall_s']:.1f} s: real-time factor "
          f"{lock['realtime_factor']:.3f} ({lock['step_us']:.0f} us/step: send 3 frames "
          f"{lock['send_us']:.0f} us, wait for THRUST+telemetry {lock['reply_us']:.0f} us, "
          f"plant and loop {lock['plant_loop_us']:.0f} us)")
    print(f"  per step: {lock['host_switches_per_step']:.2f} context switches of the host process, "
          f"{lock['board_switches_per_step']:.2f} of the board's; one system call costs "
          f"{sys_us:.1f} us here (this bench's own 4 clock reads per step are system calls too "
          f"in UML, counted in the parts above)")
    print(f"  the same without {'SCHED_BATCH' if vm.in_vm() else 'the pinning'}: "
          f"real-time factor {normal['realtime_factor']:.3f} ({normal['step_us']:.0f} us/step), "
          f"{normal['host_switches_per_step']:.2f} + {normal['board_switches_per_step']:.2f} "
          f"context switches per step")
    t = rt["timing"]
    print(f"realtime: {rt['steps']} host steps in {rt['wall_s']:.1f} s (factor "
          f"{rt['realtime_factor']:.3f}); board 500 Hz timer: wake-up lateness max "
          f"{t['jitter_max_s'] * 1e6:.0f} us, mean {t['jitter_mean_s'] * 1e6:.0f} us; step max "
          f"{t['exec_max_s'] * 1e6:.0f} us; missed periods {t['overruns']}; late replies "
          f"{rt['late_replies']}")
    (args.out / "bench.json").write_text(json.dumps({"where": where, "syscall_us": sys_us,
                                                     "lockstep": lock, "lockstep_normal_policy": normal,
                                                     "realtime": rt}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
