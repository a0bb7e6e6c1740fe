"""Arguments and steps every run-a-scenario command shares (sim, compare, sil)."""

from __future__ import annotations

import argparse
from pathlib import Path

from afsmc.controller import Controller
from afsmc.errors import UserError
from afsmc.scenario import Scenario, load_scenario

CONTROLLERS = ("float", "fixed")


def add_scenario_args(p: argparse.ArgumentParser, default_out: str) -> None:
    p.add_argument("scenario", help="a bundled scenario name (paper-known, paper-uncertain) or a .toml path")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a dotted scenario key, e.g. controller.gamma=0 (repeatable)")
    p.add_argument("--duration", type=float, default=None, metavar="S", help="override sim.duration_s")
    p.add_argument("--out", type=Path, default=Path(default_out), metavar="DIR", help="output folder")


def scenario_from_args(args: argparse.Namespace) -> Scenario:
    if args.duration is not None and not args.duration > 0:
        raise UserError(f"--duration: must be > 0, got {args.duration:g}")
    return load_scenario(args.scenario, args.overrides, args.duration)


def make_controller(kind: str, scenario: Scenario) -> Controller:
    """The controllers that run in process: the float64 reference and the firmware library
    (in sensor mode, their sensor-mode versions: afsmc.sensor_mode). controller.law: "smc"
    runs the AFSMC with gamma = 0; "pid" the float64 PID baseline (afsmc.pid), float only."""
    law = scenario.controller.law
    if law == "smc":
        scenario = scenario.with_controller(gamma=0.0)
    if law == "pid":
        if kind != "float":
            raise UserError("controller.law = \"pid\" is the float64 baseline: the firmware "
                            "implements the AFSMC (and SMC) only; run it with --controller float")
        if not scenario.sensor_mode:
            from afsmc.pid import PidController

            return PidController(scenario)
    if scenario.sensor_mode and kind in CONTROLLERS:
        from afsmc import sensor_mode

        return (sensor_mode.SensorFloatController if kind == "float"
                else sensor_mode.SensorFixedController)(scenario)
    if kind == "float":
        from afsmc.reference import FloatController

        return FloatController(scenario)
    if kind == "fixed":
        from afsmc.firmware import FixedController

        return FixedController(scenario)
    raise UserError(f"unknown controller {kind!r} (allowed: {', '.join(CONTROLLERS)})")
