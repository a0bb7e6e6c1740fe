"""`make bench-sil`: the lockstep real-time factor of the paper scenario over MAVLink/UDP
(simulated seconds per wall second): the median and the minimum of 5 runs (--runs) with host
and board pinned to one CPU and of 5 runs unpinned, the machine's load before and after, and
where the time goes, per control step (of the median run):

    plant+loop   the closed loop outside the controller (plant RK4 substeps, reference,
                 disturbance, trace), measured by timing around controller.step()
    controller   LinkController's own work (quantisation, Sample and ControlOutput objects)
    encode       packing the AFSMC_STATE_SAMPLE frame (struct, CRC, signature if signed)
    round trip   send() to the AFSMC_THRUST datagram back: both kernels' UDP paths, the
                 scheduling of two processes and the board's work
    decode       checking (CRC, signature) and unpacking the AFSMC_THRUST frame
    board CPU    the board process's user+system CPU time per step (/proc), part of the round
                 trip: its poll/recvmsg/sendto and the firmware itself

Unpinned, both sides busy-poll for their peer's turn before they block, as `afsmc sil` does
where it does not pin (transport/base.py spin_us_for, firmware/hal/linux/lockstep_spin.h):
the spins caught and run out are printed. A third group of unpinned runs without the
busy-poll is printed for comparison and is not part of the goal.

With the closed loop's C kernel (afsmc.loop_kernel; unsigned runs, the kernel built) the
loop and the exchange are C: plant+loop is then the kernel's loop outside the stepper,
controller the stepper's own work (quantisation, bookkeeping), encode the in-place frame and
its CRC, round trip the send() system call ("send", shown apart) and the wait for the reply
(the recv() that returns it: both kernels' UDP paths, the scheduling, the board), decode the
check and unpacking. AFSMC_LOOP_KERNEL=python runs the Python loop (the figures before the
kernel). The signed run always takes the Python path.

A benchmark, not a test: it prints figures and never fails on them. The in-process fixed-point
run of the same scenario is printed beside it as the ceiling."""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

from afsmc.firmware import convert
from afsmc.firmware.controller import FixedController
from afsmc.scenario import load_scenario
from afsmc.sim import run_closed_loop
from afsmc.transport.base import (LinkController, Sample, StepReply, configure_and_arm,
                                  find_board_binary, lockstep_scheduling, spin_us_for,
                                  start_board)
from afsmc.transport.mavlink_udp import MavlinkUdpLink, parse_key
from afsmc.params import board_params_from_raw


class TimedController:
    """Wraps a controller and sums the time spent inside step()."""

    def __init__(self, inner) -> None:
        self.inner = inner
        self.name = inner.name
        self.t_step = 0.0
        self.n = 0

        if hasattr(inner, "step_values"):
            self.step_values = self._step_values
        self.stepper = None
        if hasattr(inner, "c_stepper"):
            self.c_stepper = self._c_stepper

    def _c_stepper(self):
        # the closed loop's C kernel (afsmc.loop_kernel): the kernel times the stepper and
        # the MAVLink stepper its parts; read after the run
        self.stepper = self.inner.c_stepper()
        return self.stepper

    def step(self, inp):
        t = time.perf_counter()
        out = self.inner.step(inp)
        self.t_step += time.perf_counter() - t
        self.n += 1
        return out

    def _step_values(self, *args):
        t = time.perf_counter()
        out = self.inner.step_values(*args)
        self.t_step += time.perf_counter() - t
        self.n += 1
        return out

    def close(self) -> None:
        self.inner.close()


class TimedLink(MavlinkUdpLink):
    """The link's own lockstep exchange, with timers around its encode and decode steps
    (bench only); the round trip is the rest of the exchange."""

    t_exchange = t_encode = t_decode = 0.0
    words_path_ok = True  # the overrides below only time the steps: the hot path stays

    def encode_sample(self, sample: Sample) -> bytes:
        t = time.perf_counter()
        frame = super().encode_sample(sample)
        TimedLink.t_encode += time.perf_counter() - t
        return frame

    def decode_thrust(self, data: bytes) -> StepReply | None:
        t = time.perf_counter()
        reply = super().decode_thrust(data)
        TimedLink.t_decode += time.perf_counter() - t
        return reply

    def exchange(self, sample: Sample, timeout_s: float) -> StepReply:
        t = time.perf_counter()
        reply = super().exchange(sample, timeout_s)
        TimedLink.t_exchange += time.perf_counter() - t
        return reply

    # the hot path LinkController.step_values takes (no per-step objects)
    def pack_sample_words(self, seq, time_us, words):
        t = time.perf_counter()
        frame = super().pack_sample_words(seq, time_us, words)
        TimedLink.t_encode += time.perf_counter() - t
        return frame

    def unpack_thrust(self, data):
        t = time.perf_counter()
        fields = super().unpack_thrust(data)
        TimedLink.t_decode += time.perf_counter() - t
        return fields

    def exchange_words(self, seq, time_us, words, timeout_s):
        t = time.perf_counter()
        reply = super().exchange_words(seq, time_us, words, timeout_s)
        TimedLink.t_exchange += time.perf_counter() - t
        return reply


def _cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def run_mavlink(scenario, key: bytes | None, binary: Path, out: Path, spin_us: int = 0) -> dict:
    for k in ("t_exchange", "t_encode", "t_decode"):
        setattr(TimedLink, k, 0.0)
    link = TimedLink(signing_key=key, log_path=out / "link.tlog", board_bin=binary)
    proc = start_board(link, binary, "lockstep", out / "board.stderr", 10.0, spin_us=spin_us)
    try:
        raw = convert.to_raw_params(scenario.controller, scenario.sim.control_rate_hz)
        configure_and_arm(link, board_params_from_raw(raw))
        ctrl = TimedController(LinkController(link, "lockstep",
                                              control_dt_s=scenario.sim.control_dt_s))
        cpu0 = _cpu_s(proc.proc.pid)
        t0 = time.perf_counter()
        trace = run_closed_loop(scenario, ctrl, progress=None)
        wall = time.perf_counter() - t0
        cpu = _cpu_s(proc.proc.pid) - cpu0
    finally:
        link.close()
        proc.stop()
    st = ctrl.stepper
    if st is not None:   # the C kernel ran the loop
        n = len(trace.t)
        us = 1e6 / n
        tm = st.timings
        return {
            "signed": key is not None,
            "steps": n,
            "wall_s": wall,
            "loop": "C kernel (afsmc.loop_kernel)",
            "realtime_factor": trace.t[-1] / wall if n else 0.0,
            "per_step_us": {
                "total": wall * us,
                "plant+loop": (wall - st.t_step) * us,
                "controller": (st.t_step - tm["pack"] - tm["send"] - tm["wait"]
                               - tm["unpack"]) * us,
                "encode": tm["pack"] * us,
                "round trip": (tm["send"] + tm["wait"]) * us,
                "send (in round trip)": tm["send"] * us,
                "decode": tm["unpack"] * us,
                "board CPU (in round trip)": cpu * us,
            },
            "resends": tm["resends"],
            "spin_us": spin_us,
            "host_spin": {"caught": tm["spin_caught"], "ran_out": tm["spin_ran_out"]},
            "board_spin": _board_spin(out / "board.stderr"),
        }
    n = ctrl.n
    us = 1e6 / n
    return {
        "signed": key is not None,
        "steps": n,
        "wall_s": wall,
        "loop": "Python (afsmc.sim)",
        "realtime_factor": trace.t[-1] / wall if len(trace.t) else 0.0,
        "per_step_us": {
            "total": wall * us,
            "plant+loop": (wall - ctrl.t_step) * us,
            "controller": (ctrl.t_step - TimedLink.t_exchange) * us,
            "encode": TimedLink.t_encode * us,
            "round trip": (TimedLink.t_exchange - TimedLink.t_encode - TimedLink.t_decode) * us,
            "decode": TimedLink.t_decode * us,
            "board CPU (in round trip)": cpu * us,
        },
    }


def _board_spin(stderr_path: Path) -> str:
    """The board's own count of its spins, from its stop line (main.c), or ''."""
    try:
        lines = stderr_path.read_text(errors="replace").splitlines()
    except OSError:
        return ""
    for line in reversed(lines):
        if "lockstep spin" in line:
            return line.split("lockstep spin", 1)[1].strip()
    return ""


def run_inprocess(scenario) -> dict:
    ctrl = TimedController(FixedController(scenario))
    t0 = time.perf_counter()
    trace = run_closed_loop(scenario, ctrl, progress=None)
    wall = time.perf_counter() - t0
    st = ctrl.stepper
    if st is not None:
        us = 1e6 / len(trace.t)
        return {"wall_s": wall, "realtime_factor": trace.t[-1] / wall,
                "loop": "C kernel (afsmc.loop_kernel)",
                "per_step_us": {"total": wall * us, "plant+loop": (wall - st.t_step) * us,
                                "controller (firmware, called from C)": st.t_step * us}}
    us = 1e6 / ctrl.n
    return {"wall_s": wall, "realtime_factor": trace.t[-1] / wall, "loop": "Python (afsmc.sim)",
            "per_step_us": {"total": wall * us, "plant+loop": (wall - ctrl.t_step) * us,
                            "controller (ctypes firmware)": ctrl.t_step * us}}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="afsmc.bench.mavlink_bench", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenario", default="paper-uncertain")
    ap.add_argument("--duration", type=float, default=None)
    ap.add_argument("--out", default="build/bench-sil")
    ap.add_argument("--board", default=None)
    ap.add_argument("--json", default=None, help="also write the figures here")
    ap.add_argument("--runs", type=int, default=5, help="MAVLink/UDP runs, pinned and unpinned")
    args = ap.parse_args(argv)
    overrides = [f"sim.duration_s={args.duration}"] if args.duration else []
    scenario = load_scenario(args.scenario, overrides)
    binary = find_board_binary(args.board)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    s = scenario.sim
    print(f"bench-sil: {scenario.name}, {s.duration_s:g} s simulated, control {s.control_rate_hz:g} Hz, "
          f"plant {s.plant_rate_hz:g} Hz, lockstep over MAVLink/UDP on 127.0.0.1 "
          f"({os.cpu_count()} CPUs, load {os.getloadavg()[0]:.2f})")
    runs = args.runs
    with lockstep_scheduling() as cpu:  # as `afsmc sil --lockstep` runs (see its docstring)
        res = {"scenario": scenario.name, "load_before": os.getloadavg()[0],
               "in_process": run_inprocess(scenario),
               "mavlink_pinned": [run_mavlink(scenario, None, binary, out) for _ in range(runs)],
               "mavlink_signed": run_mavlink(scenario, parse_key("5a" * 32), binary, out),
               "pinned_cpu": cpu}
    with lockstep_scheduling(pin_cpu=False) as none:
        spin_us = spin_us_for(none)
        res["spin_us"] = spin_us
        res["mavlink_unpinned"] = [run_mavlink(scenario, None, binary, out, spin_us)
                                   for _ in range(runs)]
        res["mavlink_unpinned_nospin"] = [run_mavlink(scenario, None, binary, out)
                                          for _ in range(runs)]
    res["load_after"] = os.getloadavg()[0]
    print(f"  host and board pinned to CPU {cpu} (the unpinned runs: not pinned)"
          if cpu is not None else "  not pinned")

    def show(name: str, r: dict) -> None:
        print(f"  {name:24s} real-time factor {r['realtime_factor']:6.1f}x  ({r['wall_s']:.2f} s wall, "
              f"loop: {r['loop']})")
        for k, v in r["per_step_us"].items():
            print(f"      {k:28s} {v:7.2f} us/step")
        if r.get("spin_us"):
            hs = r["host_spin"]
            print(f"      busy-poll {r['spin_us']} us: host caught {hs['caught']}, ran out "
                  f"{hs['ran_out']}; board {r['board_spin'] or '(no stop line)'}")

    def median_run(rs: list[dict]) -> dict:
        return sorted(rs, key=lambda r: r["realtime_factor"])[len(rs) // 2]

    show("in-process fixed", res["in_process"])
    summary = {}
    for key, label in (("mavlink_pinned", "MAVLink/UDP pinned"),
                       ("mavlink_unpinned", "MAVLink/UDP unpinned"),
                       ("mavlink_unpinned_nospin", "unpinned, no busy-poll")):
        rs = res[key]
        rtfs = sorted(r["realtime_factor"] for r in rs)
        med = median_run(rs)
        summary[key] = {"median": med["realtime_factor"], "min": rtfs[0], "all": rtfs}
        show(f"{label} (median run)", med)
        print(f"      {len(rs)} runs: median {med['realtime_factor']:.1f}x, minimum {rtfs[0]:.1f}x "
              f"({', '.join(f'{x:.1f}' for x in rtfs)})")
    show("MAVLink/UDP signed", res["mavlink_signed"])
    res["summary"] = summary
    print(f"  load (1 min) {res['load_before']:.2f} before, {res['load_after']:.2f} after")
    print("  (unpinned, no busy-poll: for comparison, not part of the goal)")
    worst = min(summary[k]["min"] for k in ("mavlink_pinned", "mavlink_unpinned"))
    print(f"  goal: minimum of {runs} runs >= 50x over MAVLink/UDP, pinned and unpinned: "
          f"{'met' if worst >= 50 else 'not met'} (worst minimum {worst:.1f}x)")
    if args.json:
        Path(args.json).write_text(json.dumps(res, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
