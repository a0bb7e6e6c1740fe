"""A campaign end to end in this process (afsmc.campaign.run with the inline engine): one
Parquet part per task with a row per run and controller, campaign.json, --resume, failed
runs and lost tasks as records rather than a lost campaign, and report.html rendered by a
real headless Chromium."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest

from afsmc.campaign import store
from afsmc.campaign.engine import InlineEngine
from afsmc.campaign.report import rankdata, spearman, write_report
from afsmc.campaign.run import run_campaign
from afsmc.campaign.spec import load_spec
from afsmc.errors import UserError

SPEC = """name = "tiny"
base = "paper-uncertain"
runs = 3
seed = 5
controllers = ["afsmc", "smc", "float", "fixed"]
[set]
"sim.duration_s" = 1.0
[vary]
"plant.drag_coeff" = { dist = "uniform", low = 0.7, high = 1.3, relative = true }
"disturbance.components[0].amplitude_N" = { dist = "uniform", low = 1.0, high = 10.0 }
"plant.mass_kg" = { grid = [55.0, 0.01] }
"""


class CountingEngine(InlineEngine):
    """Inline, recording which tasks ran; `lose` names tasks whose worker 'dies'."""

    def __init__(self, lose: set[int] = frozenset()) -> None:
        self.ran: list[int] = []
        self.lose = lose

    def run(self, spec, tasks, lib_path, on_result):
        for t in tasks:
            self.ran.append(t.index)
            if t.index in self.lose:
                on_result(t, None, RuntimeError("worker died"))
            else:
                super().run(spec, [t], lib_path, on_result)


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    root = tmp_path_factory.mktemp("campaign")
    (root / "tiny.toml").write_text(SPEC)
    spec = load_spec(str(root / "tiny.toml"))
    out = root / "out"
    meta = run_campaign(spec, out, CountingEngine(), task_runs=2, progress=False)
    return spec, out, meta


def test_each_task_writes_a_part_with_a_row_per_run_and_controller(campaign):
    spec, out, meta = campaign
    # 3 samples x 2 masses = 6 runs in tasks of 2: three parts, 6 x 4 rows
    assert sorted(p.name for p in out.glob("part-*.parquet")) == [
        "part-00000.parquet", "part-00001.parquet", "part-00002.parquet"]
    t = store.read_all(out)
    assert t.num_rows == 24
    for col in ("run", "seed", "law", "controller", "plant.drag_coeff",
                "disturbance.components[0].amplitude_N", "plant.mass_kg", "rms_error_m",
                "max_error_late_m", "remark1_exits", "u_sha256", "error"):
        assert col in t.column_names
    rows = t.to_pylist()
    assert all((r["u_sha256"] is not None) == (r["controller"] == "fixed" and r["error"] is None)
               for r in rows)
    assert [r["plant.mass_kg"] for r in rows if r["run"] == 4] == [0.01] * 4


def test_a_diverging_run_is_a_row_with_its_error_and_the_campaign_completes(campaign):
    spec, out, meta = campaign
    rows = store.read_all(out).to_pylist()
    bad = [r for r in rows if r["plant.mass_kg"] == 0.01]
    assert len(bad) == 12 and all("the plant diverged at t = 0.000 s" in r["error"] for r in bad)
    assert all(r["rms_error_m"] is None for r in bad)
    assert all(r["error"] is None and r["rms_error_m"] > 0 for r in rows if r["plant.mass_kg"] == 55.0)
    assert (meta["rows_done"], meta["rows_failed"], meta["runs_done"]) == (12, 12, 3)


def test_campaign_json_records_the_spec_versions_counts_wall_time_and_rtf(campaign):
    spec, out, meta = campaign
    import json

    j = json.loads((out / "campaign.json").read_text())
    assert j["spec"] == SPEC and j["spec_sha256"] == spec.sha256
    assert {"afsmc", "numpy", "pyarrow", "dask", "distributed", "python"} <= set(j["versions"])
    assert j["simulated_s"] == 12 * 1.0
    assert j["aggregate_realtime_factor"] == pytest.approx(j["simulated_s"] / j["wall_s"])
    assert (j["tasks"], j["task_runs"], j["tasks_lost"]) == (3, 2, [])


def test_resume_runs_only_the_missing_tasks_and_gives_the_same_rows(campaign, tmp_path):
    spec, out, _ = campaign
    copy = tmp_path / "out"
    shutil.copytree(out, copy)
    (copy / "part-00001.parquet").unlink()
    with pytest.raises(UserError, match="already holds a campaign: add --resume"):
        run_campaign(spec, copy, InlineEngine(), progress=False)
    eng = CountingEngine()
    run_campaign(spec, copy, eng, resume=True, progress=False)
    assert eng.ran == [1]
    assert store.read_all(copy).equals(store.read_all(out))


def test_a_lost_task_is_recorded_and_resume_runs_it_again(campaign, tmp_path):
    spec, _, _ = campaign
    out = tmp_path / "lost"
    meta = run_campaign(spec, out, CountingEngine(lose={2}), task_runs=2, progress=False)
    assert [t["task"] for t in meta["tasks_lost"]] == [2] and "worker died" in meta["tasks_lost"][0]["error"]
    assert not (out / "part-00002.parquet").exists()
    eng = CountingEngine()
    meta = run_campaign(spec, out, eng, resume=True, progress=False)
    assert eng.ran == [2] and meta["tasks_lost"] == []


def test_spearman_is_the_rank_correlation_with_tied_ranks_averaged():
    import numpy as np

    assert rankdata(np.array([10.0, 30.0, 20.0, 20.0])).tolist() == [0.0, 3.0, 1.5, 1.5]
    assert spearman(np.array([1.0, 2.0, 3.0, 4.0]), np.array([1.0, 8.0, 27.0, 64.0])) == pytest.approx(1.0)
    assert spearman(np.array([1.0, 2.0, 3.0, 4.0]), np.array([4.0, 3.0, 2.0, 1.0])) == pytest.approx(-1.0)
    # hand-computed: ranks x 0 1 2 3, y 1 0 3 2: rho = 1 - 6 * 4 / (4 * 15) = 0.6
    assert spearman(np.array([1.0, 2.0, 3.0, 4.0]), np.array([2.0, 1.0, 4.0, 3.0])) == pytest.approx(0.6)


CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


def _rendered(page: Path) -> tuple[int, int]:
    # --dump-dom prints the DOM once the page has loaded: after the page's load handler
    r = subprocess.run([CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--dump-dom",
                        page.as_uri()],
                       capture_output=True, text=True, timeout=120)
    body = re.search(r"<body[^>]*>", r.stdout)
    assert body, f"chromium printed no DOM (status {r.returncode}): {r.stderr[-500:]}"
    n = re.search(r'data-images="(\d+)"', body.group(0))
    ok = re.search(r'data-images-rendered="(\d+)"', body.group(0))
    assert n and ok, f"the page's check script did not run: {body.group(0)}"
    return int(n.group(1)), int(ok.group(1))


@pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed (scripts/install-system-deps.sh installs it)")
def test_report_html_renders_every_figure_in_headless_chromium(campaign, tmp_path):
    spec, out, meta = campaign
    head = write_report(out, spec, meta)
    page = out / "report.html"
    text = page.read_text()
    n_img = text.count("<img ")
    assert n_img == 5 and "http" not in text.replace("http-equiv", "")   # self-contained
    for section in ("Headline", "Distribution of each metric", "AFSMC against SMC",
                    "Spearman", "Partial dependence", "Fixed point against float",
                    "The worst ten runs", "Failed runs (12)"):
        assert section in text
    assert text.count("afsmc sim paper-uncertain --set sim.duration_s=1.0") >= 10
    assert set(head) == {"metric", "float", "fixed"} and head["float"]["pairs"] == 3
    assert _rendered(page) == (n_img, n_img)
    # the check can fail: one image's data broken, one fewer rendered
    broken = tmp_path / "broken.html"
    broken.write_text(text.replace("base64,iVBOR", "base64,AAAAR", 1))
    assert _rendered(broken) == (n_img, n_img - 1)


def test_the_pid_baseline_runs_in_float_only_through_the_single_run_loop(tmp_path):
    (tmp_path / "pid.toml").write_text(
        'base = "paper-known"\nruns = 2\nseed = 1\ncontrollers = ["pid", "afsmc", "float", "fixed"]\n'
        '[set]\n"sim.duration_s" = 0.5\n[vary]\n"plant.mass_kg" = { dist = "uniform", low = 45, high = 55 }\n')
    spec = load_spec(str(tmp_path / "pid.toml"))
    assert spec.combos == [("pid", "float"), ("afsmc", "float"), ("afsmc", "fixed")]
    meta = run_campaign(spec, tmp_path / "out", InlineEngine(), progress=False)
    assert meta["rows_single_run"] == {"the PID law is not vectorised": 2}
    rows = store.read_all(tmp_path / "out").to_pylist()
    assert [(r["law"], r["controller"], r["batch_size"], r["engine"]) for r in rows if r["run"] == 0] == [
        ("afsmc", "fixed", 4, "batch"), ("afsmc", "float", 4, "batch"),
        ("pid", "float", 1, "single run: the PID law is not vectorised")]
    assert all(r["error"] is None for r in rows)


def test_a_rows_afsmc_sim_command_reproduces_its_thrust_words_and_metrics(campaign, tmp_path):
    import json
    import shlex
    import sys

    spec, out, _ = campaign
    rows = [r for r in store.read_all(out).to_pylist() if r["error"] is None]
    for row in (next(r for r in rows if r["controller"] == "fixed" and r["law"] == "smc"),
                next(r for r in rows if r["controller"] == "float" and r["law"] == "afsmc")):
        words = shlex.split(spec.sim_command(spec.run(row["run"]), row["law"], row["controller"]))
        assert words[:2] == ["afsmc", "sim"]
        res = subprocess.run([sys.executable, "-m", "afsmc.cli", *words[1:], "--no-figures",
                              "--out", str(tmp_path / row["controller"])],
                             capture_output=True, text=True, timeout=120)
        assert res.returncode == 0, res.stderr
        m = json.loads((tmp_path / row["controller"] / "metrics.json").read_text())
        if row["controller"] == "fixed":
            assert m["u_sha256"] == row["u_sha256"]        # bit for bit
        assert m["rms_error_m"] == pytest.approx(row["rms_error_m"], rel=1e-12)
        assert m["max_error_late_m"] == pytest.approx(row["max_error_late_m"], rel=1e-12)
