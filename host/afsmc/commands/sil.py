"""`afsmc sil`: software in the loop. The firmware runs as its own process
(build/host/thruster-board), the plant simulator talks to it only over a link.

    afsmc sil SCENARIO --transport vcan [--channel vcan0] [--lockstep|--realtime]
              [--set KEY=VALUE ...] [--duration S] [--out DIR]

Starts the board, configures it over the link (every controller parameter written and read
back), arms it, runs the scenario's closed loop against it, and writes what `afsmc sim` writes
(metrics.json with transport and u_sha256, trace.csv, figures) plus the link's log (bus.log on
vcan). Where the kernel has no SocketCAN the whole command re-runs itself inside the vcan VM
(afsmc.vm): the results land in the same --out folder, the exit status is passed through."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from afsmc import transport, vm
from afsmc.commands.common import add_scenario_args, scenario_from_args
from afsmc.errors import UserError
from afsmc.firmware import convert
from afsmc.metrics import compute_metrics
from afsmc.output import write_run
from afsmc.sim import run_closed_loop
from afsmc.transport.base import (BoardProcess, LinkController, arm, configure_board,
                                  find_board_binary, one_cpu_for_lockstep)
from afsmc.transport.params import board_params_from_raw


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("sil", help="run a scenario against the board firmware over a link (vcan, ...)")
    add_scenario_args(p, "results/sil")
    links = transport.available()
    p.add_argument("--transport", choices=sorted(links), default="vcan",
                   help="the link to the board (default vcan)")
    mode = p.add_mutually_exclusive_group()
    mode.add_argument("--lockstep", dest="mode", action="store_const", const="lockstep",
                      help="each sample runs exactly one control step (default; deterministic)")
    mode.add_argument("--realtime", dest="mode", action="store_const", const="realtime",
                      help="the board's 500 Hz timer steps the latest sample; paced to the wall clock")
    p.set_defaults(mode="lockstep")
    p.add_argument("--board", default=None, metavar="PATH",
                   help="the board firmware binary (default build/host/thruster-board)")
    p.add_argument("--no-figures", action="store_true", help="write metrics and trace only")
    p.add_argument("--no-vm", action="store_true",
                   help="never re-run inside the vcan VM (fail if the link is not available here)")
    for cls in links.values():
        cls.add_arguments(p)
    p.set_defaults(func=run)


def _vm_argv(args: argparse.Namespace, out: Path) -> list[str]:
    argv = [sys.executable, "-m", "afsmc.cli", "sil", str(args.scenario), "--transport",
            args.transport, f"--{args.mode}", "--out", str(out), "--no-vm"]
    for o in args.overrides:
        argv += ["--set", o]
    if args.duration is not None:
        argv += ["--duration", repr(args.duration)]
    if args.board:
        argv += ["--board", str(Path(args.board).resolve())]
    if args.no_figures:
        argv.append("--no-figures")
    if getattr(args, "channel", None):
        argv += ["--channel", args.channel]
    return argv


def run(args: argparse.Namespace) -> int:
    scenario = scenario_from_args(args)  # validate before any VM boot
    link_cls = transport.get(args.transport)
    out = Path(args.out).resolve()
    if not args.no_vm and link_cls.needs_vm(args):
        out.mkdir(parents=True, exist_ok=True)
        return vm.run_in_vm(_vm_argv(args, out), rwdirs=[out], channel=getattr(args, "channel", "vcan0"))
    result = run_sil(scenario, link_cls, args, out)
    m = result["metrics"]
    print(json.dumps({k: m.get(k) for k in ("scenario", "transport", "sil_mode", "rms_error_m",
                                            "max_error_late_m", "realtime_factor", "u_sha256")}))
    print(f"wrote {out}/metrics.json, trace.csv, {link_cls.log_name}"
          f"{'' if args.no_figures else ' and figures'}")
    return 0


def run_sil(scenario, link_cls, args: argparse.Namespace, out: Path) -> dict:
    """The SIL run itself (on a kernel with the link available). Returns metrics and trace."""
    out.mkdir(parents=True, exist_ok=True)
    binary = find_board_binary(args.board)
    raw = convert.to_raw_params(scenario.controller, scenario.sim.control_rate_hz)
    values = board_params_from_raw(raw)
    link = link_cls.from_args(args, out / link_cls.log_name)
    link.prepare()
    # Not inside the emulated VM: there the gain was not measured, and one run looked slower.
    with one_cpu_for_lockstep(args.mode == "lockstep" and not vm.in_vm()):
        return _run_board(scenario, link, binary, values, args, out)


def _run_board(scenario, link, binary: Path, values: dict[str, int], args: argparse.Namespace,
               out: Path) -> dict:
    proc = BoardProcess(binary, [*link.firmware_args(), f"--{args.mode}"],
                        stderr_path=out / "board.stderr")
    report_end = None
    try:
        link.open()
        link.wait_ready(15.0)
        link.command("DISARM")
        link.command("CLEAR_COUNTERS")
        if args.mode == "realtime":
            # 500 Hz of THRUST + telemetry is more than an emulated host keeps up with:
            # telemetry every 5th period (s, d_hat, K held in between); thrust every period
            values = {**values, "BRD_TELEM_DIV": 5}
        configure_board(link, values)
        arm(link)
        ctrl = LinkController(link, args.mode, control_dt_s=scenario.sim.control_dt_s)
        t0 = time.perf_counter()
        trace = run_closed_loop(scenario, ctrl, progress=None)
        wall = time.perf_counter() - t0
        link.command("DISARM", 5.0)   # ends a realtime stream; counters and timing stay
        if hasattr(link, "drain"):
            link.drain()
        report_end = link.report(5.0)
    except Exception:
        if not proc.alive():
            raise UserError(f"the board process exited ({proc.proc.returncode}): "
                            f"{proc.stderr_text().strip()[-500:]}") from None
        raise
    finally:
        link.close()
        board_rc = proc.stop()
    metrics = compute_metrics(trace, scenario, "fixed", link.name, wall)
    metrics["sil_mode"] = args.mode
    metrics["board"] = {
        "binary": str(binary),
        "exit_status": board_rc,
        "mode_at_end": ctrl.last_mode,
        "faults": report_end.faults if report_end else {},
        "counters": report_end.counters if report_end else {},
        "timing": report_end.timing if report_end else {},
        "late_replies": ctrl.late_replies,
        "setpoint_stale_steps": ctrl.stale_setpoints,
    }
    metrics["log"] = link.log_name
    c = scenario.controller
    write_run(out, trace, metrics, c.phi / c.lambda_, with_figures=not args.no_figures)
    return {"metrics": metrics, "trace": trace}
