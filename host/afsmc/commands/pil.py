"""`afsmc pil`: processor in the loop. The board's Cortex-M image itself (build/<target>/
pil_board.elf, the ELF that would be flashed) runs under qemu-system-arm and closes the loop
with the host's plant over the image's UART.

    afsmc pil SCENARIO --target cortex-m4|cortex-m3|cortex-m0plus [--set KEY=VALUE ...]
              [--duration S] [--out DIR] [--no-figures] [--no-reference] [--realtime]
              [--link mavlink|slcan]

Starts QEMU (afsmc.qemu: the UART on a local TCP socket, -icount shift=0), connects with
pymavlink (afsmc.transport.mavlink_tcp), configures the board with the parameter protocol,
arms it, runs the scenario in lockstep and writes what `afsmc sil` writes: metrics.json
(transport "pil-uart", target, u_sha256, and target_metrics: what the image measured on
itself), trace.csv, the figures and link.tlog; QEMU's stdout and stderr stay in the folder.
Unless --no-reference, the in-process fixed-point run of the same scenario gives the digest
the PIL run must equal (exit status 1 if it differs).

--link slcan: the CAN protocol instead, the DBC's frames as SLCAN lines on the same UART
(build/<target>/pil_board_slcan.elf, the board's CAN adapter), driven by the vcan link's code
through python-can's slcan interface (afsmc.transport.slcan_tcp): transport "pil-slcan",
lockstep only; CAN has no frame for the image's own measurements (no target_metrics).

--realtime: QEMU without -icount, so guest time is the host's clock; the image's SysTick runs
the board's 500 Hz loop on the latest sample (firmware/hal/cortexm/pil_main.c) and the host
paces the plant to the wall clock. The board's step-timer lateness is in metrics.json
(board.timing). That is the timing of an emulation on a shared host, not of silicon."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from afsmc import params, qemu
from afsmc.commands.common import add_scenario_args, scenario_from_args
from afsmc.commands.sil import _reference_sha
from afsmc.errors import UserError
from afsmc.firmware import convert
from afsmc.metrics import compute_metrics
from afsmc.output import write_run
from afsmc.params import board_params_from_raw
from afsmc.sim import run_closed_loop
from afsmc.transport.base import (REALTIME_TELEMETRY_EVERY, LinkController, LinkError,
                                  configure_and_arm, lockstep_scheduling, telemetry_divider)
from afsmc.transport.mavlink_tcp import MavlinkTcpLink

TRANSPORT = "pil-uart"
REALTIME_WATCHDOG_US = 250_000   # the watchdog parameter (host_role "watchdog_us") in realtime



def _raise_if_the_image_stopped(board, target) -> None:
    """A link error while the image has stopped (or reported a fault) is the image's failure:
    raised as one line with its exit status and its report, QEMU stopped."""
    if not board.alive() or board.fault_report():
        board.stop()
        why = board.fault_report() or board.stderr_text().strip()[-400:]
        raise UserError(f"the {target.name} image under QEMU stopped (exit status "
                        f"{board.exit_status}): {why}") from None

def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("pil", help="run a scenario against the board's Cortex-M image under QEMU, "
                                   "over its UART (processor in the loop)")
    add_scenario_args(p, "results/pil")
    p.add_argument("--target", required=True, choices=sorted(qemu.TARGETS),
                   help="the image and its QEMU machine: cortex-m4 (mps2-an386), "
                        "cortex-m3 (mps2-an385), cortex-m0plus (microbit)")
    p.add_argument("--no-figures", action="store_true", help="write metrics and trace only")
    p.add_argument("--no-reference", action="store_true",
                   help="do not run the in-process fixed-point reference for the u_sha256 check")
    p.add_argument("--link", choices=("mavlink", "slcan"), default="mavlink",
                   help="the protocol on the UART: MAVLink 2 (default) or the CAN frames as "
                        "SLCAN lines")
    p.add_argument("--realtime", action="store_true",
                   help="QEMU without icount; the image's SysTick runs the 500 Hz loop; paced "
                        "to the wall clock (emulation timing, not silicon timing)")
    p.add_argument("--no-pin", action="store_true",
                   help="do not pin this process and QEMU to one CPU")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    scenario = scenario_from_args(args)
    t = qemu.target(args.target)
    if args.link == "slcan" and args.realtime:
        raise UserError("--realtime: the SLCAN image runs lockstep only (use --link mavlink)")
    qemu.image_path(t, args.link)  # a missing image is named before anything starts
    out = Path(args.out).resolve()
    expected = None if args.no_reference or args.realtime else _reference_sha(scenario)
    if args.link == "slcan":
        result = run_pil_slcan(scenario, t, out, figures=not args.no_figures, pin=not args.no_pin)
    else:
        result = run_pil(scenario, t, out, figures=not args.no_figures, pin=not args.no_pin,
                         realtime=args.realtime)
    m = result["metrics"]
    if expected is not None:
        m["u_sha256_in_process"] = expected
        m["u_sha256_matches_in_process"] = m["u_sha256"] == expected
        from afsmc.output import write_metrics

        write_metrics(out / "metrics.json", m)
    tm = m.get("target_metrics") or {}
    line = {"scenario": m["scenario"], "transport": m["transport"], "target": m["target"],
            "sil_mode": m["sil_mode"], "rms_error_m": m["rms_error_m"],
            "realtime_factor": m["realtime_factor"], "u_sha256": m["u_sha256"],
            "u_sha256_matches_in_process": m.get("u_sha256_matches_in_process")}
    if args.realtime:
        line.update({"jitter_max_s": m["board"]["timing"].get("jitter_max_s"),
                     "overruns": m["board"]["timing"].get("overruns"),
                     "late_replies": m["board"]["late_replies"]})
    elif "step_instructions" in tm:
        line.update({"step_instructions_mean": tm["step_instructions"]["mean"],
                     "step_instructions_max": tm["step_instructions"]["max"],
                     "core_instructions_mean": tm["core_instructions"]["mean_minus_timer"]})
    line.update({"stack_hwm_bytes": tm.get("stack_hwm_bytes"),
                 "uart_bytes_per_step": tm.get("uart_bytes_per_step")})
    print(json.dumps(line))
    print(f"wrote {out}/metrics.json, trace.csv, {m['log']}, qemu.stderr"
          f"{'' if args.no_figures else ' and figures'}")
    if expected is not None and not m["u_sha256_matches_in_process"]:
        print("afsmc: error: u_sha256 differs from the in-process fixed-point run")
        return 1
    return 0


def target_metrics(before, after, board_steps: int, realtime: bool = False) -> dict:
    """target_metrics of metrics.json from the image's AFSMC_TARGET_STATUS at ARM (before)
    and after DISARM (after). Ticks are SysTick ticks of the core clock; under QEMU
    -icount shift=0 each instruction takes 1 ns, so a tick is 1e9 / tick_hz instructions.
    Realtime (no icount): a tick is 1 / tick_hz of emulated time, paced by the host's clock;
    the spans are then given in microseconds, and no instruction count can be had."""
    if realtime:
        tm = target_metrics(before, after, board_steps)
        us = 1e6 / after.tick_hz / tm["instructions_per_tick"]  # instructions -> us
        for key in ("step_instructions", "core_instructions"):
            tm[key.replace("instructions", "time_us")] = {
                k: (v * us if isinstance(v, float) and k != "count" else v)
                for k, v in tm.pop(key).items()}
        tm.pop("step_instructions_histogram")
        tm["measured_by"] = ("the image's SysTick under QEMU without icount: emulated time "
                             "paced to the host's clock, not instructions and not silicon time")
        for k in ("instructions_per_tick", "timer_overhead_instructions"):
            tm.pop(k)
        return tm
    ipt = 1e9 / after.tick_hz
    overhead = after.timer_overhead_ticks_x256 / 256 * ipt

    def series(sum_ticks: int, n: int, max_ticks: int) -> dict:
        mean = (sum_ticks * ipt / n) if n else None
        return {"mean": mean, "max": max_ticks * ipt, "count": n,
                "mean_minus_timer": None if mean is None else mean - overhead}

    steps = after.steps_timed - before.steps_timed
    step = series(after.step_ticks_sum - before.step_ticks_sum, steps, after.step_ticks_max)
    step["min"] = after.step_ticks_min * ipt
    core = series(after.core_ticks_sum - before.core_ticks_sum,
                  after.core_calls - before.core_calls, after.core_ticks_max)
    rx = after.uart_rx_bytes - before.uart_rx_bytes
    tx = after.uart_tx_bytes - before.uart_tx_bytes
    n = max(board_steps, 1)
    bin_insn = after.hist_bin_ticks * ipt
    base_insn = after.hist_base_ticks * ipt
    hist = [a - b for a, b in zip(after.step_hist, before.step_hist)]
    return {
        "measured_by": ("the image's SysTick (core clock, CLKSOURCE=1) read before and after: "
                        "step = a sample frame handed to the MAVLink adapter until its "
                        "AFSMC_THRUST is written to the UART (parse, CRC, board layer, core, "
                        "pack, polled transmit); core = afsmc_step alone (linked with "
                        "--wrap=afsmc_step). Under -icount shift=0 one instruction is 1 ns, so "
                        f"one tick is {ipt:g} instructions: each reading is exact to one tick "
                        f"(+-{ipt:g} instructions); QEMU is not cycle-accurate: instructions, "
                        "not cycles"),
        "tick_hz": after.tick_hz,
        "instructions_per_tick": ipt,
        "timer_overhead_instructions": overhead,
        "timer_backsteps_at_reset": after.timer_backsteps,
        "step_instructions": step,
        "step_instructions_histogram": {
            "bin_instructions": bin_insn,
            "note": "[from, to, steps]; from None: and below, to None: and above",
            "bins": [[base_insn + i * bin_insn if i else None,
                      base_insn + (i + 1) * bin_insn if i + 1 < len(hist) else None, c]
                     for i, c in enumerate(hist)],
        },
        "core_instructions": core,
        "stack_hwm_bytes": after.stack_hwm_bytes,
        "stack_size_bytes": after.stack_size_bytes,
        "uart_rx_bytes": rx,
        "uart_tx_bytes": tx,
        "uart_bytes_per_step": {"rx": rx / n, "tx": tx / n},
        "uart_bytes_note": ("between the board's report at ARM and the one at DISARM: the "
                            "samples and replies, plus the 1 Hz housekeeping (heartbeat, "
                            "status, telemetry at 10 Hz of SysTick time) and the DISARM request"),
        "uart_rx_overruns": after.uart_rx_overruns,
        "uart_ring_drops": after.uart_ring_drops,
        "stream_resyncs": after.resyncs,
        "uptime_ms": after.uptime_ms,
        "target": after.target,
    }


def run_pil(scenario, t: qemu.Target, out: Path, figures: bool = True, pin: bool = True,
            bad_bytes: bytes | None = None, realtime: bool = False) -> dict:
    """The PIL run. bad_bytes (tests): written to the UART after arming, before the run."""
    out.mkdir(parents=True, exist_ok=True)
    raw = convert.to_raw_params(scenario.controller, scenario.sim.control_rate_hz)
    values = board_params_from_raw(raw)
    mode = "realtime" if realtime else "lockstep"
    if realtime:  # as afsmc sil: telemetry every 5th period, thrust every period
        values = {**values, telemetry_divider(): REALTIME_TELEMETRY_EVERY}
        # QEMU's UART costs 0.04-0.1 ms of wall time per received byte here: the ARM's
        # answer and the status requests after it take longer than the board's 20 ms
        # watchdog, which would trip before the first sample arrives
        wdg = params.by_host_role("watchdog_us").name
        values[wdg] = max(values.get(wdg, 0), REALTIME_WATCHDOG_US)
    with lockstep_scheduling(pin_cpu=pin and not realtime):
        board = qemu.QemuBoard(t, out, icount=not realtime, realtime=realtime)
        link = MavlinkTcpLink(board.endpoint, log_path=out / MavlinkTcpLink.log_name)
        try:
            link.open()
            link.wait_ready(15.0)
            configure_and_arm(link, values)
            before = link.target_status()
            if bad_bytes:
                link.send_bytes(bad_bytes)
            ctrl = LinkController(link, mode, control_dt_s=scenario.sim.control_dt_s)
            t0 = time.perf_counter()
            trace = run_closed_loop(scenario, ctrl, progress=True,
                                    label=f"{scenario.name} on {t.name} (QEMU {t.machine}) over its UART ({mode})")
            wall = time.perf_counter() - t0
            link._inbox = [m for m in link._inbox if m.get_type() != "AFSMC_TARGET_STATUS"]
            link.command("DISARM", 5.0)
            after = link.target_status()
            # the board's report from after its last step (realtime: an older periodic one
            # can still be on its way behind the UART's backlog)
            for _ in range(5):
                report_end = link.report(5.0)
                if report_end.counters.get("steps", 0) >= after.core_calls - before.core_calls:
                    break
        except (LinkError, OSError):
            _raise_if_the_image_stopped(board, t)
            raise
        finally:
            link.close()
            qemu_rc = board.stop()
    metrics = compute_metrics(trace, scenario, "fixed", TRANSPORT, wall)
    metrics["sil_mode"] = mode
    metrics["target"] = t.name
    metrics["qemu"] = {"machine": t.machine, "cpu": t.cpu, "uart": t.uart, "argv": board.argv,
                       "exit_status": qemu_rc, "stderr": board.stderr_path.name}
    metrics["board"] = {
        "image": str(board.elf),
        "mode_at_end": ctrl.last_mode,
        "faults": report_end.faults,
        "counters": report_end.counters,
        "late_replies": ctrl.late_replies,
        "samples_sent": link.samples_sent,   # resends included: equal to the steps when none was lost
        "setpoint_stale_steps": ctrl.stale_setpoints,
        "timing": report_end.timing,
    }
    if realtime:
        metrics["board"]["timing_note"] = (
            "the board's own step-timer lateness and step time (SysTick microseconds) under "
            "QEMU without icount on a shared host: emulation timing, not silicon timing")
    metrics["target_metrics"] = target_metrics(before, after, report_end.counters.get("steps", 0),
                                               realtime)
    metrics["log"] = MavlinkTcpLink.log_name
    c = scenario.controller
    write_run(out, trace, metrics, c.phi / c.lambda_, with_figures=figures)
    return {"metrics": metrics, "trace": trace}


def run_pil_slcan(scenario, t: qemu.Target, out: Path, figures: bool = True,
                  pin: bool = True) -> dict:
    """The PIL run with the CAN protocol over the UART (SLCAN), lockstep."""
    from afsmc.transport.slcan_tcp import SlcanTcpLink

    out.mkdir(parents=True, exist_ok=True)
    raw = convert.to_raw_params(scenario.controller, scenario.sim.control_rate_hz)
    values = board_params_from_raw(raw)
    with lockstep_scheduling(pin_cpu=pin):
        board = qemu.QemuBoard(t, out, link="slcan")
        link = SlcanTcpLink(board.endpoint, log_path=out / SlcanTcpLink.log_name)
        try:
            link.open()
            link.wait_ready(15.0)
            configure_and_arm(link, values)
            ctrl = LinkController(link, "lockstep", control_dt_s=scenario.sim.control_dt_s)
            t0 = time.perf_counter()
            trace = run_closed_loop(scenario, ctrl, progress=True,
                                    label=f"{scenario.name} on {t.name} (QEMU {t.machine}) "
                                          f"over SLCAN on its UART")
            wall = time.perf_counter() - t0
            link.command("DISARM", 5.0)
            report_end = link.report(5.0)
        except (LinkError, OSError):
            _raise_if_the_image_stopped(board, t)
            raise
        finally:
            link.close()
            qemu_rc = board.stop()
    metrics = compute_metrics(trace, scenario, "fixed", SlcanTcpLink.name, wall)
    metrics["sil_mode"] = "lockstep"
    metrics["target"] = t.name
    metrics["qemu"] = {"machine": t.machine, "cpu": t.cpu, "uart": t.uart, "argv": board.argv,
                       "exit_status": qemu_rc, "stderr": board.stderr_path.name}
    metrics["board"] = {"image": str(board.elf), "mode_at_end": ctrl.last_mode,
                        "faults": report_end.faults, "counters": report_end.counters,
                        "late_replies": ctrl.late_replies}
    metrics["log"] = SlcanTcpLink.log_name
    c = scenario.controller
    write_run(out, trace, metrics, c.phi / c.lambda_, with_figures=figures)
    return {"metrics": metrics, "trace": trace}
