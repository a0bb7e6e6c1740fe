"""Stored golden outputs (tests/data/golden_outputs.json): exact expected words reviewed
once, next to the host = MCU comparison (tests/test_mcu_golden.py), so that a change of the
arithmetic shared by every build fails here until the file is updated on purpose
(tools/golden_outputs.py, with the reason in the commit).

- hand-checked steps: single steps whose words are worked out by hand (each entry says how);
- the two paper cases closed loop with the fixed-point core (100 s, 50 000 thrust words):
  their u_sha256 is the lockstep SIL's;
- every golden-vector case (host build of the runner): the digest of all its output words,
  also from the host runner built with the paths the host build does not take (ARMv6-M's
  16x16 products, FX_MUL16 = 1; the core's non-GNU fallbacks), so that those are checked
  against the same reviewed words without an emulator."""

from __future__ import annotations

import hashlib
import json
import subprocess
from pathlib import Path

import pytest

from afsmc import golden
from afsmc.firmware import FixedController
from afsmc.firmware.convert import RawInput, RawParams
from afsmc.metrics import u_sha256
from afsmc.scenario import load_scenario
from afsmc.sim import run_closed_loop

ROOT = Path(__file__).resolve().parents[1]
DATA = json.loads((ROOT / "tests" / "data" / "golden_outputs.json").read_text())
UPDATE = "a deliberate arithmetic change updates tests/data/golden_outputs.json (tools/golden_outputs.py)"


def test_the_paper_digests_are_the_reviewed_lockstep_ones():
    assert DATA["closed_loop"]["paper-known"]["u_sha256"].startswith("04425da2")
    assert DATA["closed_loop"]["paper-uncertain"]["u_sha256"].startswith("1f429c63")


@pytest.mark.parametrize("step", DATA["steps"], ids=[s["name"] for s in DATA["steps"]])
def test_hand_checked_step(step):
    p = dict(DATA["params"][step["params"]])
    p["centres_q4"] = tuple(p["centres_q4"])
    fx = FixedController.from_raw(RawParams(**p))
    out = fx.step_raw(RawInput(*step["input"]))
    got = {k: int(getattr(out, k)) for k in step["expect"]}
    assert got == step["expect"], step["why"]


@pytest.mark.parametrize("name", sorted(DATA["closed_loop"]))
def test_paper_case_closed_loop_thrust_words(name):
    want = DATA["closed_loop"][name]
    sc = load_scenario(name)
    words = run_closed_loop(sc, FixedController(sc)).u_raw
    assert (len(words), words[:4], words[-1]) == (want["steps"], want["first"], want["last"]), UPDATE
    assert u_sha256(words) == want["u_sha256"], UPDATE


@pytest.fixture(scope="module")
def manifest():
    runner = ROOT / "build" / "host" / "golden_runner"
    proc = subprocess.run(["make", "-s", "-C", str(ROOT), str(runner.relative_to(ROOT))],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    m = golden.generate(ROOT / "build" / "golden", runner, log=lambda *_: None)
    return {c["name"]: c for c in m["cases"]}


def test_golden_vector_cases_are_the_stored_ones(manifest):
    assert sorted(manifest) == sorted(DATA["vectors"]), UPDATE


@pytest.mark.parametrize("name", sorted(DATA["vectors"]))
def test_golden_vector_outputs(manifest, name):
    want = DATA["vectors"][name]
    got = manifest[name]
    assert got["vec_sha256"] == want["vec_sha256"], (
        f"the inputs of golden case {name} changed (host/afsmc/golden.py or the float "
        f"reference): its stored outputs no longer apply; {UPDATE}")
    assert (got["status"], got["steps_run"], got["sat_events"]) == (
        want["status"], want["steps_run"], want["sat_events"]), UPDATE
    assert got["u_sha256"] == want["u_sha256"], UPDATE
    assert got["out_sha256"] == want["out_sha256"], UPDATE


# the host runner built with the code paths only other targets or compilers take
# (firmware/mcu.mk MCU_HOST_VARIANTS)
VARIANTS = ("mul16", "nognu")


@pytest.fixture(scope="module")
def variant_outputs(manifest):
    runners = [ROOT / "build" / "host" / f"golden_runner-{v}" for v in VARIANTS]
    proc = subprocess.run(["make", "-s", "-C", str(ROOT), *(str(r.relative_to(ROOT)) for r in runners)],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    out_dir = ROOT / "build" / "golden"
    outs = {}
    for v, runner in zip(VARIANTS, runners):
        for name, case in manifest.items():
            out = out_dir / f"{name}.{v}.out"
            golden.run_host(runner, out_dir / case["vec"], out)
            outs[(v, name)] = out.read_bytes()
    return outs


@pytest.mark.parametrize("variant", VARIANTS)
@pytest.mark.parametrize("name", sorted(DATA["vectors"]))
def test_golden_vector_outputs_of_the_paths_the_host_build_does_not_take(variant_outputs,
                                                                        variant, name):
    data = variant_outputs[(variant, name)]
    want = DATA["vectors"][name]
    out = golden.decode_output(data)
    assert (out.status, out.steps) == (want["status"], want["steps_run"]), variant
    assert u_sha256(out.thrust_words) == want["u_sha256"], variant
    assert hashlib.sha256(data).hexdigest() == want["out_sha256"], variant
