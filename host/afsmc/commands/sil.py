"""`afsmc sil`: software in the loop. The firmware runs as its own process
(build/host/thruster-board), the plant simulator talks to it only over a link.

    afsmc sil SCENARIO [SCENARIO ...] --transport vcan [--channel vcan0] [--lockstep|--realtime]
              [--set KEY=VALUE ...] [--duration S] [--out DIR]

Starts the board, configures it over the link (every controller parameter written and read
back), arms it, runs the scenario's closed loop against it, and writes what `afsmc sim` writes
(metrics.json with transport and u_sha256, trace.csv, figures) plus the link's log (bus.log on
vcan). Where the kernel has no SocketCAN the whole command re-runs itself inside the vcan VM
(afsmc.vm), one boot for every case: the results land in the same --out folder.

With several scenarios, each case writes to --out/<case>/; a case that fails does not stop the
others; the command ends with a table (case, transport, RMS error, late max error, real-time
factor, whether u_sha256 equals the in-process fixed-point run's) and exits 1 if any case
failed. The in-process digests are computed here, outside any VM: before the cases, or beside
the VM while it runs them; then the figures are drawn and the table printed here too.""" 

from __future__ import annotations

import argparse
import json
import logging
import sys
import time
import traceback
from pathlib import Path

from afsmc import params, transport, vm
from afsmc.commands.common import add_scenario_args, scenario_from_args
from afsmc.errors import UserError
from afsmc.firmware import convert
from afsmc.metrics import compute_metrics
from afsmc.output import write_run
from afsmc.sim import run_closed_loop
from afsmc.transport.base import (REALTIME_TELEMETRY_EVERY, BoardProcess, LinkController,
                                  board_args, configure_and_arm, find_board_binary,
                                  lockstep_scheduling, spin_us_for, start_board,
                                  telemetry_divider)
from afsmc.params import board_params_from_raw

log = logging.getLogger(__name__)


# where a case that failed inside the VM leaves its reason, for the host's table
ERROR_FILE = "error.txt"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("sil", help="run a scenario against the board firmware over a link (vcan, ...)")
    add_scenario_args(p, "results/sil")
    p.add_argument("more_scenarios", nargs="*", metavar="SCENARIO",
                   help="more scenarios: each runs into --out/<case>/, then a summary table")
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
    p.add_argument("--no-pin", action="store_true",
                   help="lockstep, natively: do not pin host and board to one CPU; each then "
                        "busy-polls 50 us for the other's turn (faster with two idle CPUs, and "
                        "keeps both busy)")
    p.add_argument("--no-reference", action="store_true",
                   help="do not run the in-process fixed-point reference for the u_sha256 check")
    p.add_argument("--no-summary", action="store_true",
                   help=argparse.SUPPRESS)  # in the VM: the host prints the table
    g = p.add_argument_group("faults (lockstep; protocol/FAULTS.md)")
    g.add_argument("--fault", action="append", default=[], metavar="KIND=VALUE",
                   help="inject a fault, e.g. loss=0.02, outage=40:0.1, delay=1:1, "
                        "corrupt=0.01@to_board, board_reset=30, rearm=never (repeatable; "
                        "replaces the scenario's faults.KIND)")
    g.add_argument("--seed", type=int, default=None, metavar="N",
                   help="the fault injector's seed (faults.seed)")
    for cls in links.values():
        cls.add_arguments(p)
    p.set_defaults(func=run)


def _vm_argv(args: argparse.Namespace, out: Path, scenarios: list[str]) -> list[str]:
    argv = [sys.executable, "-m", "afsmc.cli", "sil", *scenarios, "--transport",
            args.transport, f"--{args.mode}", "--out", str(out), "--no-vm", "--no-reference",
            # the host draws the figures, natively, and prints the table after them: in the
            # VM, importing matplotlib and drawing took longer than a case's bus traffic
            "--no-figures", "--no-summary"]
    for o in args.overrides:
        argv += ["--set", o]
    if args.duration is not None:
        argv += ["--duration", repr(args.duration)]
    if args.board:
        argv += ["--board", str(Path(args.board).resolve())]
    if getattr(args, "channel", None):
        argv += ["--channel", args.channel]
    return argv


def _reference_metrics(scenario) -> dict:
    """The metrics of the in-process fixed-point run of the scenario without its faults."""
    from afsmc.commands.common import make_controller

    ctrl = make_controller("fixed", scenario)
    try:
        trace = run_closed_loop(scenario, ctrl, progress=False)
    finally:
        ctrl.close()
    return compute_metrics(trace, scenario, "fixed", "inprocess")


def _reference_sha(scenario, progress: bool = True) -> str | None:
    """u_sha256 of the in-process fixed-point run: what a transparent lockstep link gives."""
    from afsmc.commands.common import make_controller

    try:
        ctrl = make_controller("fixed", scenario)   # the sensor mode's in sensor mode
    except UserError:
        return None  # e.g. smoothing = "tanh": the firmware refuses it, and so will the board
    try:
        trace = run_closed_loop(scenario, ctrl, progress=progress,
                                label=f"{scenario.name} fixed in process (reference digest)")
    finally:
        ctrl.close()
    return compute_metrics(trace, scenario, "fixed", "inprocess")["u_sha256"]


class _HostWork:
    """What the host does while the VM runs the cases, in one thread: the in-process digests
    of the cases (quietly: the VM's lines are on the terminal meanwhile; one line when done),
    then the figures of each case as soon as its metrics.json appears (the guest writes it
    last, whole: output.write_run). A reference that fails leaves its case without a digest
    (the table says n/a), with the reason logged."""

    POLL_S = 0.25

    def __init__(self, references, figures: dict[str, object]) -> None:
        import threading

        self.references = references
        self.figures = figures  # case folder -> scenario
        self.digests: dict[str, str] = {}
        self.vm_done = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        t0 = time.monotonic()
        for sc in self.references:
            try:
                sha = _reference_sha(sc, progress=False)
            except Exception as exc:  # reported, and the case's digest check is n/a
                log.error("%s: in-process reference failed: %s", sc.name, exc)
                continue
            if sha:
                self.digests[sc.name] = sha
        if self.references:
            log.info("in-process reference digests of %d case(s) computed on the host in "
                     "%.1f s, beside the VM", len(self.digests), time.monotonic() - t0)
        pending = list(self.figures)
        while pending:
            last_look = self.vm_done.is_set()  # after the VM: one more look, then stop
            for folder in [f for f in pending if (Path(f) / "metrics.json").exists()]:
                pending.remove(folder)
                try:
                    _figures_of([self.figures[folder]], {self.figures[folder].name: Path(folder)})
                except Exception as exc:
                    log.error("figures of %s failed: %s", folder, exc)
            if last_look:
                break
            self.vm_done.wait(self.POLL_S)

    def start(self) -> None:
        self.thread.start()

    def finish(self) -> None:
        self.vm_done.set()
        self.thread.join()


def run(args: argparse.Namespace) -> int:
    from afsmc.faultspec import cli_overrides

    args.overrides = [*args.overrides, *cli_overrides(getattr(args, "fault", []) or [],
                                                      getattr(args, "seed", None))]
    args.fault, args.seed = [], None  # now in the overrides (also for the VM's command line)
    names = [str(args.scenario), *args.more_scenarios]
    scenarios = []
    for name in names:  # validate every case before any VM boot
        args.scenario = name
        scenarios.append(scenario_from_args(args))
    link_cls = transport.get(args.transport)
    for sc in scenarios:
        if sc.faults.active and args.mode != "lockstep":
            from afsmc.transport.realtime_faults import check_realtime

            check_realtime(sc.faults, sc.name)   # loss, burst_loss, delay in ms, duplicate, outage
    out = Path(args.out).resolve()
    many = len(names) > 1
    outs = {sc.name: (out / sc.name if many else out) for sc in scenarios}
    if len(outs) != len(scenarios):
        raise UserError("the same scenario twice: each case needs its own output folder")
    expected: dict[str, str] = {}
    want_reference = args.mode == "lockstep" and not args.no_reference
    if not args.no_vm and link_cls.needs_vm(args):
        out.mkdir(parents=True, exist_ok=True)
        for case_out in outs.values():  # the table reads what the VM writes: nothing stale
            for stale in ("metrics.json", "metrics.json.tmp", "trace.csv", ERROR_FILE):
                (case_out / stale).unlink(missing_ok=True)
        # the in-process digests are computed here while the VM runs the cases, and each
        # case's figures drawn as soon as the guest has written its trace: the VM keeps one
        # CPU busy, this work takes another
        host = _HostWork([sc for sc in scenarios if not sc.faults.active] if want_reference else [],
                         {str(outs[sc.name]): sc for sc in scenarios} if not args.no_figures else {})
        host.start()
        try:
            rc = vm.run_in_vm(_vm_argv(args, out, names), rwdirs=[out],
                              channel=getattr(args, "channel", "vcan0"))
        finally:
            host.finish()
        expected.update(host.digests)
        mismatched = _summary(scenarios, outs, expected, {}, link_cls.name)
        if many:
            print(f"results in {out}/")
        return rc if rc != 0 else (1 if mismatched else 0)
    if want_reference:
        for sc in scenarios:
            if sc.faults.active:
                continue  # its fault-free reference is part of its faults object
            sha = _reference_sha(sc)
            if sha:
                expected[sc.name] = sha
    failed: dict[str, str] = {}
    for sc in scenarios:
        case_out = outs[sc.name]
        try:
            result = run_sil(sc, link_cls, args, case_out)
        except UserError as exc:
            if not many:
                raise
            failed[sc.name] = str(exc)
            print(f"afsmc: error: {sc.name}: {exc}", file=sys.stderr)
            continue
        except Exception as exc:  # a bug: say where, go on with the other cases
            if not many:
                raise
            failed[sc.name] = f"{type(exc).__name__}: {exc}"
            traceback.print_exc()
            continue
        m = result["metrics"]
        print(json.dumps({k: m.get(k) for k in ("scenario", "transport", "sil_mode", "rms_error_m",
                                                "max_error_late_m", "realtime_factor", "u_sha256")}))
        if m.get("faults"):
            f = m["faults"]
            print(json.dumps({"faults": {k: f[k] for k in ("injected", "board_counted", "failsafe",
                                                           "rearms", "reconfigures", "windows",
                                                           "rms_error_ratio") if k in f}}))
        print(f"wrote {case_out}/metrics.json, trace.csv, {link_cls.log_name}"
              f"{'' if args.no_figures else ' and figures'}")
    if args.no_summary:  # in the VM: the host compares the digests and prints the table
        for name, why in failed.items():  # ... with the reason of each failed case
            outs[name].mkdir(parents=True, exist_ok=True)
            (outs[name] / ERROR_FILE).write_text(why + "\n")
        return 1 if failed else 0
    mismatched = _summary(scenarios, outs, expected, failed, link_cls.name)
    if many:
        print(f"results in {out}/")
    return 1 if failed or mismatched else 0


def _figures_of(scenarios, outs: dict[str, Path]) -> None:
    """The figures of the cases the VM ran, drawn here from their trace.csv."""
    from afsmc.output import draw_figures, read_trace

    for sc in scenarios:
        case_out = outs[sc.name]
        try:
            metrics = json.loads((case_out / "metrics.json").read_text())
            trace = read_trace(case_out / "trace.csv")
        except (OSError, ValueError):
            continue  # the case failed in the VM: the table says so
        c = sc.controller
        draw_figures(case_out, trace, metrics, c.phi / c.lambda_)
        print(f"wrote {case_out}/ figures (depth, control, error, disturbance)")


def _fmt(value, scale: float = 1.0) -> str:
    """A table cell; metrics.json holds null for a value that was not finite."""
    return "-" if not isinstance(value, (int, float)) else f"{value * scale:.3f}"


def _summary(scenarios, outs: dict[str, Path], expected: dict[str, str], failed: dict[str, str],
             link_name: str) -> bool:
    """Prints the closing table; True if some lockstep digest differs from in process."""
    rows = []
    mismatch = False
    for sc in scenarios:
        if sc.name in failed:
            rows.append((sc.name, link_name, "-", "-", "-", "-", "FAILED: " + failed[sc.name][:60]))
            continue
        try:
            m = json.loads((outs[sc.name] / "metrics.json").read_text())
        except (OSError, ValueError):
            try:
                why = (outs[sc.name] / ERROR_FILE).read_text().strip()
            except OSError:
                why = "no metrics.json"
            rows.append((sc.name, link_name, "-", "-", "-", "-", "FAILED: " + why[:60]))
            continue
        want = expected.get(sc.name)
        if m.get("faults"):
            same = "n/a (faults)"
        elif m.get("sil_mode") != "lockstep" or want is None:
            same = "n/a"
        else:
            same = "yes" if m.get("u_sha256") == want else "NO"
            mismatch |= same == "NO"
        rows.append((sc.name, m.get("transport", link_name), _fmt(m.get("rms_error_m"), 1e3),
                     _fmt(m.get("max_error_late_m"), 1e3), _fmt(m.get("realtime_factor")), same,
                     "ok" if same != "NO" else "DIGEST DIFFERS"))
    head = ("case", "transport", "RMS error [mm]", "late max error [mm]", "real-time factor",
            "u_sha256 = in process", "status")
    widths = [max(len(str(r[i])) for r in [head, *rows]) for i in range(len(head))]
    print()
    for r in [head, tuple("-" * w for w in widths), *rows]:
        print("  ".join(str(c).ljust(w) for c, w in zip(r, widths)).rstrip())
    return mismatch


def run_sil(scenario, link_cls, args: argparse.Namespace, out: Path) -> dict:
    """The SIL run itself (on a kernel with the link available). Returns metrics and trace."""
    out.mkdir(parents=True, exist_ok=True)
    binary = find_board_binary(args.board)
    raw = convert.to_raw_params(scenario.controller, scenario.sim.control_rate_hz)
    values = board_params_from_raw(raw)
    if scenario.sensor_mode:   # the board's mode parameter set to its sensor mode, and the rest
        if args.mode != "lockstep":
            raise UserError(f"{scenario.name}: the sensor mode runs in lockstep only")
        values.update(convert.sensor_mode_param_values(convert.sensor_mode_words(scenario)))
    link = link_cls.from_args(args, out / link_cls.log_name)
    link.prepare()
    if args.mode != "lockstep":
        return _run_board(scenario, link, binary, values, args, out)
    # the VM has one CPU and nothing else to run: batch turns there; natively one CPU (and
    # so no busy-poll, spin_us_for) unless --no-pin; in the VM's emulated CPUs the busy-poll
    # was never measured: none
    pin = not vm.in_vm() and not args.no_pin
    with lockstep_scheduling(pin_cpu=pin, batch=vm.in_vm()) as cpu:
        spin_us = 0 if vm.in_vm() else spin_us_for(cpu)
        return _run_board(scenario, link, binary, values, args, out,
                          {"pinned_cpu": cpu, "spin_us": spin_us})


def _run_board(scenario, link, binary: Path, values: dict[str, int], args: argparse.Namespace,
               out: Path, scheduling: dict | None = None) -> dict:
    """scheduling (lockstep): the CPU pinned to (or None) and the busy-poll, each side."""
    spin_us = scheduling["spin_us"] if scheduling else 0
    proc = start_board(link, binary, args.mode, out / "board.stderr", 15.0, spin_us=spin_us)
    report_end = None
    faults = scenario.faults if scenario.faults.link_active and args.mode == "lockstep" else None
    rt_faults = None
    if scenario.faults.link_active and args.mode == "realtime":
        from afsmc.transport.realtime_faults import RealtimeFaultyLink

        rt_faults = RealtimeFaultyLink(link, scenario.faults)
    holder = {"proc": proc, "n": 0}

    def restart() -> None:
        """faults.board_reset: the board process killed (SIGKILL: no clean shutdown) and
        started again; it comes back DISARMED with its default parameters."""
        old = holder["proc"]
        old.proc.kill()
        old.proc.wait()
        old.stop()
        holder["n"] += 1
        holder["proc"] = BoardProcess(binary, board_args(link, args.mode, link.lockstep_spin_us),
                                      stderr_path=out / f"board-restart{holder['n']}.stderr")
        link.wait_ready(15.0)

    try:
        if args.mode == "realtime":
            # 500 Hz of THRUST + telemetry is more than an emulated host keeps up with:
            # telemetry every 5th period (s, d_hat, K held in between); thrust every period
            values = {**values, telemetry_divider(): REALTIME_TELEMETRY_EVERY}
        configure_and_arm(link, values)
        if faults is not None:
            from afsmc.transport.faults import FaultyLinkController

            wdg = params.by_host_role("watchdog_us")
            wdg_s = wdg.to_si(values.get(wdg.name, wdg.default))
            ctrl = FaultyLinkController(link, faults, scenario.sim.control_dt_s, values, wdg_s,
                                        restart=restart)
        else:
            ctrl = LinkController(link if rt_faults is None else rt_faults, args.mode,
                                  control_dt_s=scenario.sim.control_dt_s)
            if rt_faults is not None:
                ctrl.esc_hold_s = scenario.faults.esc_hold_s   # the ESC model, on sim time
            if scenario.faults.sensor_active:
                ctrl.rearm_after_s = scenario.faults.rearm_after_s
        t0 = time.perf_counter()
        trace = run_closed_loop(scenario, ctrl, progress=True,
                                label=f"{scenario.name} fixed over {link.name} ({args.mode})",
                                sensor_faults=scenario.faults.sensor_active)
        wall = time.perf_counter() - t0
        link.command("DISARM", 5.0)   # ends a realtime stream; counters and timing stay
        if hasattr(link, "drain"):
            link.drain()
        report_end = link.report(5.0)
    except Exception:
        proc = holder["proc"]
        if not proc.alive():
            raise UserError(f"the board process exited ({proc.proc.returncode}): "
                            f"{proc.stderr_text().strip()[-500:]}") from None
        raise
    finally:
        link.close()
        proc = holder["proc"]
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
    if scheduling is not None:
        metrics["scheduling"] = dict(scheduling)
        if link.lockstep_spin_counts is not None:
            metrics["scheduling"]["host_spin"] = dict(link.lockstep_spin_counts)
    if faults is not None:
        from afsmc.faultmetrics import faults_object

        metrics["faults"] = faults_object(faults, ctrl, trace, _reference_metrics(scenario),
                                          report_end, scenario.sim.control_dt_s,
                                          sensor_mode=scenario.sensor_mode)
    elif rt_faults is not None:
        from afsmc.faultmetrics import realtime_faults_object

        metrics["faults"] = realtime_faults_object(scenario.faults, rt_faults, ctrl, trace,
                                                   _reference_metrics(scenario), report_end)
    elif scenario.faults.sensor_active:
        from afsmc.faultmetrics import sensor_faults_object

        metrics["faults"] = sensor_faults_object(scenario.faults, ctrl, trace,
                                                 _reference_metrics(scenario), report_end)
    c = scenario.controller
    write_run(out, trace, metrics, c.phi / c.lambda_, with_figures=not args.no_figures)
    return {"metrics": metrics, "trace": trace}
