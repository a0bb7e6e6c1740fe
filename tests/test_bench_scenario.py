"""Scenario loading: the bundled cases, overrides, and every kind of bad file refused with one
line that names the file, the key and the problem (no traceback, non-zero exit)."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from afsmc.errors import ScenarioError
from afsmc.scenario import bundled_names, load_scenario

GOOD = (Path(__file__).resolve().parents[1] / "host/afsmc/scenarios/paper-known.toml").read_text()


def afsmc(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "afsmc.cli", *args], capture_output=True,
                          text=True, cwd=cwd, timeout=120)


def test_both_paper_cases_are_bundled_by_name():
    assert {"paper-known", "paper-uncertain"} <= set(bundled_names())
    unc = load_scenario("paper-uncertain")
    assert (unc.plant.mass_kg, unc.plant.drag_coeff) == (55.0, 275.0)
    assert (unc.controller.mass_hat_kg, unc.controller.mu, unc.controller.drag_bound) == (49.75, 1.1, 25.0)
    assert load_scenario("paper-known").sim.control_steps == 50_000


def test_set_overrides_a_dotted_key_and_duration_overrides_the_run_length():
    sc = load_scenario("paper-known", ["controller.gamma=0", "controller.smoothing=tanh"], 5.0)
    assert sc.controller.gamma == 0.0 and sc.controller.smoothing == "tanh"
    assert sc.sim.duration_s == 5.0


def test_initial_depth_defaults_to_the_trajectory_start():
    text = GOOD.replace("[initial]\ndepth_m = 0.0\nvelocity_m_s = 0.0\n", "")
    assert "[initial]" not in text
    from afsmc.scenario import parse_scenario
    import tomllib
    assert parse_scenario(tomllib.loads(text), "x.toml").initial.depth_m == 0.0


BAD_CASES = {
    "unknown_key": (("mass_kg = 50.0", "mass_kg = 50.0\nmas_kg = 3.0"), "plant.mas_kg", "unknown key"),
    "wrong_type": (("eta = 0.1", 'eta = "fast"'), "controller.eta", "expected a number"),
    "mass_not_positive": (("mass_kg = 50.0", "mass_kg = 0.0"), "plant.mass_kg", "must be > 0"),
    "mass_hat_negative": (("mass_hat_kg = 50.0", "mass_hat_kg = -1.0"), "controller.mass_hat_kg", "must be > 0"),
    "phi_not_positive": (("phi = 0.01", "phi = 0.0"), "controller.phi", "must be > 0"),
    "rates_do_not_divide": (("control_rate_hz = 500", "control_rate_hz = 300"), "sim.control_rate_hz",
                            "not a whole multiple"),
    "unknown_reference_kind": (('kind = "cosine"', 'kind = "square"'), "reference.kind", "unknown kind"),
    "unknown_disturbance_kind": (('kind = "sine"', 'kind = "gust"'), "disturbance.components[0].kind",
                                 "unknown kind"),
    "unknown_smoothing": (('smoothing = "sat"', 'smoothing = "sign"'), "controller.smoothing", "unknown smoothing"),
    "mu_below_one": (("mu = 1.0", "mu = 0.9"), "controller.mu", "must be >= 1"),
    "centres_not_increasing": (("-1.0e-3, -0.5e-3", "-0.5e-3, -1.0e-3"), "controller.centers", "increasing"),
    "missing_key": (("lambda = 0.6\n", ""), "controller.lambda", "missing required key"),
    "rate_is_float": (("plant_rate_hz = 1000", "plant_rate_hz = 1000.0"), "sim.plant_rate_hz",
                      "expected an integer"),
}


@pytest.mark.parametrize("case", sorted(BAD_CASES))
def test_bad_scenario_is_refused_with_one_line_naming_file_key_and_problem(tmp_path, case):
    (old, new), key, problem = BAD_CASES[case]
    assert old in GOOD
    path = tmp_path / f"{case}.toml"
    path.write_text(GOOD.replace(old, new, 1))
    with pytest.raises(ScenarioError) as exc:
        load_scenario(str(path))
    assert exc.value.key == key and problem in exc.value.problem
    r = afsmc("sim", str(path), "--out", str(tmp_path / "out"))
    assert r.returncode != 0
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert str(path) in lines[0] and key in lines[0] and problem in lines[0]
    assert "Traceback" not in r.stderr
    assert not (tmp_path / "out").exists(), "a refused scenario must not leave results behind"


def test_invalid_toml_and_unknown_names_are_refused_in_one_line(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text("[sim\nduration_s = 1\n")
    for target, needle in ((str(path), "not valid TOML"), ("no-such-case", "unknown scenario")):
        r = afsmc("sim", target, "--out", str(tmp_path / "o"))
        assert r.returncode == 2 and needle in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_bad_override_is_refused_naming_the_key(tmp_path):
    r = afsmc("sim", "paper-known", "--set", "controller.phi=-1", "--out", str(tmp_path / "o"))
    assert r.returncode == 2 and "controller.phi" in r.stderr and "must be > 0" in r.stderr


def test_sim_writes_metrics_trace_and_figures(tmp_path):
    out = tmp_path / "run"
    r = afsmc("sim", "paper-known", "--duration", "4", "--out", str(out))
    assert r.returncode == 0, r.stderr
    m = json.loads((out / "metrics.json").read_text())
    for key in ("scenario", "controller", "transport", "duration_s", "control_steps", "rms_error_m",
                "max_error_m", "max_error_late_m", "rms_u_N", "max_abs_u_N",
                "u_total_variation_N_per_s", "rms_dhat_error_N", "wall_s", "realtime_factor"):
        assert key in m, key
    assert m["transport"] == "inprocess" and m["control_steps"] == 2000
    header = (out / "trace.csv").read_text().splitlines()[0]
    assert header.split(",")[:9] == ["t", "z", "z_d", "error", "velocity", "u", "s", "d_hat", "d"]
    assert len((out / "trace.csv").read_text().splitlines()) == 2001
    for fig in ("depth.png", "control.png", "error.png", "disturbance.png"):
        assert (out / fig).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_progress_reports_plain_lines_when_stderr_is_not_a_terminal(tmp_path):
    """A pipe gets one line at least every 10 % (or 10 s): case, simulated time, wall time,
    real-time factor; never a carriage-return bar."""
    r = afsmc("sim", "paper-known", "--duration", "4", "--no-figures", "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    lines = r.stderr.splitlines()
    assert "\r" not in r.stderr
    assert len(lines) >= 10, r.stderr
    pat = re.compile(r"^afsmc: paper-known float: t = (\d+\.\d)/4\.0 s \( *(\d+) %\), wall "
                     r"\d+\.\d s, \d+\.\d\dx real time")
    pcts = []
    for line in lines:
        m = pat.match(line)
        assert m, line
        pcts.append(int(m.group(2)))
    assert pcts[-1] == 100 and lines[-1].split("t = ")[1].startswith("4.0/4.0")
    assert all(b - a <= 10 for a, b in zip([0] + pcts, pcts)), pcts


def test_paper_writes_five_figures_and_a_metrics_table(tmp_path):
    out = tmp_path / "paper"
    r = afsmc("paper", "--duration", "6", "--out", str(out))
    assert r.returncode == 0, r.stderr
    figs = sorted(p.name for p in out.glob("fig*.png"))
    assert figs == ["fig2_depth_tracking.png", "fig3_control_action.png", "fig4_tracking_error.png",
                    "fig5_disturbance_estimate.png", "fig6_error_uncertain.png"]
    table = (out / "metrics.md").read_text()
    assert table.count("| paper-") == 4 and "AFSMC" in table and "SMC" in table
    rows = json.loads((out / "metrics.json").read_text())
    assert {(m["scenario"], m["law"]) for m in rows} == {
        (c, law) for c in ("paper-known", "paper-uncertain") for law in ("AFSMC", "SMC")}
    for m in rows:
        assert (out / f"{m['scenario']}-{m['law'].lower()}" / "trace.csv").exists()


@pytest.mark.parametrize("args, needle", [
    (["--set", "plant.mass_kg=1e-6", "--duration", "1"], "the plant diverged"),
    (["--set", "plant.mass_kg=1e-6", "--duration", "1", "--controller", "fixed"], "the plant diverged"),
    (["--duration", "1e-9"], "shorter than one control period"),
    (["--set", "sim.duration_s=1e300"], "sim.duration_s: must be <="),
    (["--set", "controller"], "expected KEY=VALUE"),
    (["--duration", "1", "--out", "/proc/no-such-dir/x"], "/proc/no-such-dir: No such file"),
])
def test_bad_run_arguments_are_refused_in_one_line(tmp_path, args, needle):
    if "--out" not in args:
        args = [*args, "--out", str(tmp_path / "o")]
    r = afsmc("sim", "paper-known", "--no-figures", *args)
    assert r.returncode == 2, r.stderr
    assert needle in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert "Traceback" not in r.stderr


def test_a_scenario_that_is_not_utf8_is_refused_in_one_line(tmp_path):
    path = tmp_path / "latin1.toml"
    path.write_bytes(GOOD.replace("# Case 1", "# Caf\xe9").encode("latin-1"))
    r = afsmc("sim", str(path), "--out", str(tmp_path / "o"))
    assert r.returncode == 2 and "not a UTF-8 text file" in r.stderr and "Traceback" not in r.stderr
