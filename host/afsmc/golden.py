"""Golden vectors: the same raw input words fed to the firmware core on the host and on every
Cortex-M target, whose outputs must then agree bit for bit.

`python -m afsmc.golden --out build/golden --host-runner build/host/golden_runner` writes,
per case, `<case>.vec` (raw parameters + input words, the format of firmware/mcu/runner.c)
and `<case>.host.out` (what the host build of the same runner computes), plus
`manifest.json` (cases, statuses, SHA-256 of the thrust words). The Cortex-M images run the
same `.vec` files under qemu-system-arm (tests/test_mcu_golden.py) and must write identical
`.out` files.

Cases:
  * paper-known, paper-uncertain: the states of a closed-loop float64 run of each paper
    scenario (afsmc.sim + afsmc.reference), quantised with the one boundary conversion
    (afsmc.firmware.convert.quantise_input), the whole 100 s (50 000 steps);
  * smc-paper-known: the same states with gamma = 0 (classical SMC);
  * edge-grid: every combination of eight extreme words (INT32_MIN, INT32_MIN+1, -1000 m,
    -1, 0, 1, +1000 m, INT32_MAX) on the five inputs (32 768 steps): saturation everywhere;
  * edge-physical: random states within and beyond the physical ranges (depth -10..1100 m,
    speed +-4 m/s, huge tracking errors, negative depths), log-uniform magnitudes;
  * edge-random32: uniformly random int32 words;
  * adapt-saturate: a large constant error each way with a large gamma, so the D^
    accumulators run into their clamps and back;
  * s-sweep: s swept LSB by LSB-ish across all seven fuzzy-set centres (through velocity,
    then through the depth error, so lambda z~ has fractional parts);
  * params-*: other valid parameter sets (heavy vehicle, mu = 2, tiny phi, large lambda,
    small thrust limit, wide centres) on a stretch of the paper states;
  * refuse-*: parameter sets afsmc_configure must refuse, one per status code (the status
    word itself is compared across targets).
`bench-paper-uncertain.vec` (the first 10 s of paper-uncertain: the mean) and
`bench-edge.vec` (a sample of edge-grid and edge-physical: the worst case) are the inputs of
`make bench-mcu`.
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import random
import struct
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

from afsmc import paths
from afsmc.metrics import u_sha256

IN_MAGIC = 0x56474641   # 'AFGV'
OUT_MAGIC = 0x4F474641  # 'AFGO'
VERSION = 1
PARAM_WORDS = 19
IN_WORDS = 5
OUT_WORDS = 7
OUT_FIELDS = ("thrust_uN", "s_q4", "d_hat_uN", "k_uN", "sat_q30", "psi_index", "psi_w_q30")
INT32_MIN = -(1 << 31)
INT32_MAX = (1 << 31) - 1
FORMAT_KEY = "golden-v1"
PAPER_SCENARIOS = ("paper-known", "paper-uncertain")
BENCH_SECONDS = 10.0

# The inputs depend on these files (closed-loop float runs and the boundary conversion):
# regenerate when any of them changes.
_INPUT_SOURCES = ("golden.py", "sim.py", "reference.py", "plant.py", "scenario.py",
                  "disturbance.py", "firmware/convert.py")


@dataclass(frozen=True)
class Case:
    name: str
    params: tuple[int, ...]          # PARAM_WORDS raw words, afsmc_params_t order
    inputs: list[tuple[int, int, int, int, int]]
    expect_status: int | None = None  # the afsmc_configure status this case must give


@dataclass
class RunnerOutput:
    status: int
    steps: int
    rows: list[tuple[int, ...]]       # per step: OUT_FIELDS
    final_steps: int
    sat_events: tuple[int, ...]
    d_hat_q32: tuple[int, ...]
    fnv1a: int

    @property
    def thrust_words(self) -> list[int]:
        return [r[0] for r in self.rows]


# --------------------------------------------------------------------------- file formats

def params_words(raw) -> tuple[int, ...]:
    """A RawParams (afsmc.firmware.convert) as the 19 words of afsmc_params_t."""
    words = (raw.mass_hat_q16, raw.drag_hat_q36, raw.mu_q16, raw.drag_bound_q36, raw.delta_uN,
             raw.lambda_q24, raw.eta_q4, raw.phi_q4, raw.gamma_q16, raw.period_us,
             *raw.centres_q4, raw.thrust_limit_uN, raw.smoothing)
    if len(words) != PARAM_WORDS:
        raise ValueError(f"expected {PARAM_WORDS} parameter words, got {len(words)}")
    return tuple(int(w) for w in words)


def _u32(v: int) -> int:
    if not INT32_MIN <= v <= 0xFFFFFFFF:
        raise ValueError(f"{v} does not fit a 32-bit word")
    return v & 0xFFFFFFFF


def _s32(u: int) -> int:
    return u - (1 << 32) if u & 0x80000000 else u


def encode_vectors(case: Case) -> bytes:
    head = struct.pack("<4I", IN_MAGIC, VERSION, PARAM_WORDS, len(case.inputs))
    body = struct.pack(f"<{PARAM_WORDS}I", *(_u32(w) for w in case.params))
    flat = [_u32(w) for row in case.inputs for w in row]
    return head + body + struct.pack(f"<{len(flat)}I", *flat)


def decode_output(data: bytes) -> RunnerOutput:
    """Parses a runner output file (format in firmware/mcu/runner.c) and checks its FNV-1a."""
    n = len(data) // 4
    if len(data) % 4 or n < 7:
        raise ValueError(f"runner output of {len(data)} bytes is not a whole header")
    w = struct.unpack(f"<{n}I", data)
    magic, version, status, steps, per_step, n_sat, n_sets = w[:7]
    if magic != OUT_MAGIC or version != VERSION or per_step != OUT_WORDS:
        raise ValueError("not a golden runner output file (magic/version/layout)")
    expected = 7 + steps * per_step + 1 + n_sat + 2 * n_sets + 1
    if n != expected:
        raise ValueError(f"runner output has {n} words, expected {expected}")
    rows = [tuple(_s32(x) for x in w[7 + k * per_step: 7 + (k + 1) * per_step])
            for k in range(steps)]
    i = 7 + steps * per_step
    final_steps = w[i]
    sat = tuple(w[i + 1: i + 1 + n_sat])
    i += 1 + n_sat
    dh = tuple(_s64(w[i + 2 * k] | (w[i + 2 * k + 1] << 32)) for k in range(n_sets))
    fnv = w[-1]
    if fnv1a(data[:-4]) != fnv:
        raise ValueError("runner output FNV-1a does not match its contents")
    return RunnerOutput(status, steps, rows, final_steps, sat, dh, fnv)


def _s64(u: int) -> int:
    return u - (1 << 64) if u & (1 << 63) else u


def fnv1a(data: bytes) -> int:
    h = 2166136261
    for b in data:
        h = ((h ^ b) * 16777619) & 0xFFFFFFFF
    return h


def first_difference(a: RunnerOutput, b: RunnerOutput) -> str | None:
    """A readable description of the first place two outputs differ, or None."""
    if a.status != b.status:
        return f"configure status {a.status} != {b.status}"
    if a.steps != b.steps:
        return f"step count {a.steps} != {b.steps}"
    for k, (ra, rb) in enumerate(zip(a.rows, b.rows)):
        if ra != rb:
            diffs = ", ".join(f"{f} {x} != {y}" for f, x, y in zip(OUT_FIELDS, ra, rb) if x != y)
            return f"step {k}: {diffs}"
    if a.sat_events != b.sat_events:
        return f"saturation counters {a.sat_events} != {b.sat_events}"
    if a.d_hat_q32 != b.d_hat_q32:
        return f"final D^ {a.d_hat_q32} != {b.d_hat_q32}"
    if a.final_steps != b.final_steps:
        return f"state step counter {a.final_steps} != {b.final_steps}"
    return None


# --------------------------------------------------------------------------- the cases

def _paper_inputs(name: str) -> tuple[object, list[tuple[int, int, int, int, int]]]:
    """Closed-loop float64 run of a paper scenario; the quantised state of every step."""
    from afsmc.firmware.convert import quantise_input
    from afsmc.reference import FloatController
    from afsmc.scenario import load_scenario
    from afsmc.sim import run_closed_loop

    scenario = load_scenario(name)
    inner = FloatController(scenario)
    rows: list[tuple[int, int, int, int, int]] = []

    class Recorder:
        name = "float"

        def step(self, inp):
            rows.append(quantise_input(inp).as_tuple())
            return inner.step(inp)

        def close(self) -> None:
            pass

    run_closed_loop(scenario, Recorder())
    return scenario, rows


def _raw(scenario, **changes):
    from afsmc.firmware.convert import to_raw_params
    p = dataclasses.replace(scenario.controller, **changes) if changes else scenario.controller
    return to_raw_params(p, scenario.sim.control_rate_hz)


def _clamp32(v: float) -> int:
    """A synthetic test word (not an SI sample: those go through convert.quantise_input)."""
    return max(INT32_MIN, min(INT32_MAX, int(round(v))))


def build_cases() -> list[Case]:
    cases: list[Case] = []
    paper = {}
    for name in PAPER_SCENARIOS:
        scenario, rows = _paper_inputs(name)
        paper[name] = (scenario, rows)
        cases.append(Case(name, params_words(_raw(scenario)), rows, 0))
    known, known_rows = paper["paper-known"]
    unc, unc_rows = paper["paper-uncertain"]
    unc_params = params_words(_raw(unc))
    rate = unc.sim.control_rate_hz
    cases.append(Case("smc-paper-known", params_words(_raw(known, gamma=0.0)), known_rows[:10000], 0))
    cases.append(Case("bench-paper-uncertain", unc_params, unc_rows[:int(BENCH_SECONDS * rate)], 0))

    # Every combination of extreme words on the five inputs.
    extremes = (INT32_MIN, INT32_MIN + 1, -1_000_000_000, -1, 0, 1, 1_000_000_000, INT32_MAX)
    grid = [(a, b, c, d, e) for a in extremes for b in extremes for c in extremes
            for d in extremes for e in extremes]
    cases.append(Case("edge-grid", unc_params, grid, 0))

    rng = random.Random(20080101)

    def logu(max_abs: float) -> float:
        """Signed, log-uniform magnitude from 1e-3 um up to max_abs (micro-units)."""
        return rng.choice((-1, 1)) * 10 ** rng.uniform(-3, __import__("math").log10(max_abs))

    phys = []
    for _ in range(20000):
        z = rng.choice((rng.uniform(-10e6, 1100e6), logu(1.1e9)))
        z_d = rng.choice((z + logu(1e7), rng.uniform(0, 1000e6), 0.0, 1000e6))
        v = logu(4e6)
        phys.append((_clamp32(z), _clamp32(v), _clamp32(z_d), _clamp32(logu(4e6)),
                     _clamp32(logu(2e7))))
    cases.append(Case("edge-physical", unc_params, phys, 0))
    # The bench's worst-case input: a sixteenth of the grid and a tenth of the physical set.
    cases.append(Case("bench-edge", unc_params, grid[::16] + phys[::10], 0))
    cases.append(Case("edge-random32", unc_params,
                      [tuple(rng.randint(INT32_MIN, INT32_MAX) for _ in range(5)) for _ in range(10000)], 0))

    # D^ into its clamps: +10 m error (s > 0, D^ falls), then -10 m, then back to tracking.
    adapt = ([(10_000_000, 0, 0, 0, 0)] * 6000 + [(-10_000_000, 0, 0, 0, 0)] * 12000
             + [(0, 0, 0, 0, 0)] * 2000)
    cases.append(Case("adapt-saturate", params_words(_raw(unc, gamma=5000.0)), adapt, 0))

    sweep = [(0, v, 0, 0, 0) for v in range(-6000, 6001)]
    sweep += [(e, 0, 0, 0, 0) for e in range(-10000, 10001)]
    sweep += [(z, 3, z - 7, -2, 1) for z in range(-12000, 12001, 3)]
    cases.append(Case("s-sweep", params_words(_raw(known)), sweep, 0))

    stretch = unc_rows[:5000]
    variants = {
        "params-heavy": dict(mass_hat_kg=2000.0, drag_hat=5000.0),
        "params-mu2": dict(mu=2.0, drag_bound=100.0),
        "params-tiny-phi": dict(phi=1e-6),
        "params-large-lambda": dict(lambda_=50.0, gamma=10000.0),
        "params-wide-centres": dict(centers=(-2.0, -1.0, -0.5, 0.0, 0.5, 1.0, 2.0)),
        "params-no-robust-terms": dict(delta_N=0.0, eta=0.0),
    }
    for name, changes in variants.items():
        cases.append(Case(name, params_words(_raw(unc, **changes)), stretch, None))
    from afsmc.firmware.convert import to_raw_params
    small = to_raw_params(unc.controller, rate, thrust_limit_N=10.0)
    cases.append(Case("params-thrust-limit-10N", params_words(small), stretch, 0))

    # Refusals: (name, field index in afsmc_params_t, raw value, expected status).
    refusals = [("mass", 0, 0, 2), ("drag-hat", 1, -1, 3), ("mu", 2, 65535, 4),
                ("drag-bound", 3, -1, 5), ("delta", 4, -1, 6), ("lambda", 5, 0, 7),
                ("eta", 6, -1, 8), ("phi", 7, 0, 9), ("gamma", 8, -1, 10),
                ("period-zero", 9, 0, 11), ("period-long", 9, 1_000_001, 11),
                ("centres", 13, unc_params[12], 12), ("thrust-limit", 17, 0, 13),
                ("smoothing", 18, 1, 14)]
    for name, idx, value, status in refusals:
        p = list(unc_params)
        p[idx] = value
        cases.append(Case(f"refuse-{name}", tuple(p), stretch[:3], status))
    return cases


# --------------------------------------------------------------------------- generation

def inputs_key() -> str:
    h = hashlib.sha256(FORMAT_KEY.encode())
    pkg = Path(__file__).resolve().parent
    for rel in _INPUT_SOURCES:
        h.update(rel.encode())
        h.update((pkg / rel).read_bytes())
    h.update(paths.require(paths.PARAM_TABLE, "generated").read_bytes())  # convert's scales
    for toml in sorted((pkg / "scenarios").glob("paper-*.toml")):
        h.update(toml.read_bytes())
    return h.hexdigest()


def run_host(runner: Path, vec: Path, out: Path) -> None:
    proc = subprocess.run([str(runner), str(vec), str(out)], capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"{runner} {vec}: exit {proc.returncode}: {proc.stdout}{proc.stderr}")


# QEMU machine per target: the M0+ images run on the micro:bit's Cortex-M0 (same ARMv6-M
# instruction set); -icount makes the run deterministic and independent of the host's load.
QEMU_MACHINE = {"cortex-m0plus": "microbit", "cortex-m3": "mps2-an385", "cortex-m4": "mps2-an386"}
MCU_TARGETS = tuple(QEMU_MACHINE)


def run_qemu(target: str, elf: Path, vec: Path, out: Path, timeout_s: float = 300.0) -> str:
    """Runs the golden runner image of `target` on `vec` under qemu-system-arm (semihosting),
    writing `out`; returns the console line. Raises RuntimeError on a non-zero exit."""
    cmd = ["qemu-system-arm", "-M", QEMU_MACHINE[target], "-nographic", "-monitor", "none",
           "-serial", "none", "-icount", "shift=0,align=off",
           "-semihosting-config", f"enable=on,target=native,arg=runner,arg={vec},arg={out}",
           "-kernel", str(elf)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s)
    console = (proc.stdout + proc.stderr).strip()
    if proc.returncode != 0:
        raise RuntimeError(f"{target} on {vec.name}: qemu exit {proc.returncode}: {console}")
    return console


def generate(out_dir: Path, host_runner: Path, force: bool = False, log=print) -> dict:
    """Writes the vector files (only when their sources changed, or with force) and always
    recomputes the host outputs (the core may have changed). Returns the manifest."""
    out_dir.mkdir(parents=True, exist_ok=True)
    manifest_path = out_dir / "manifest.json"
    key = inputs_key()
    old = json.loads(manifest_path.read_text()) if manifest_path.exists() else {}
    reuse = (not force and old.get("inputs_key") == key
             and all((out_dir / c["vec"]).exists() for c in old.get("cases", [])))
    if reuse:
        entries = [{k: c[k] for k in ("name", "vec", "steps", "vec_sha256", "expect_status")}
                   for c in old["cases"]]
    else:
        log("golden: generating input vectors (closed-loop float runs of the paper scenarios)")
        entries = []
        for case in build_cases():
            data = encode_vectors(case)
            vec = f"{case.name}.vec"
            (out_dir / vec).write_bytes(data)
            entries.append({"name": case.name, "vec": vec, "steps": len(case.inputs),
                            "vec_sha256": hashlib.sha256(data).hexdigest(),
                            "expect_status": case.expect_status})
    for e in entries:
        host_out = out_dir / f"{e['name']}.host.out"
        run_host(host_runner, out_dir / e["vec"], host_out)
        data = host_out.read_bytes()
        out = decode_output(data)
        if e["expect_status"] is not None and out.status != e["expect_status"]:
            raise RuntimeError(f"golden case {e['name']}: afsmc_configure gave status "
                               f"{out.status}, expected {e['expect_status']}")
        e.update({"host_out": host_out.name, "status": out.status, "steps_run": out.steps,
                  "out_sha256": hashlib.sha256(data).hexdigest(),
                  "u_sha256": u_sha256(out.thrust_words),
                  "sat_events": list(out.sat_events)})
    manifest = {"format": FORMAT_KEY, "inputs_key": key, "host_runner": str(host_runner),
                "cases": entries}
    manifest_path.write_text(json.dumps(manifest, indent=2) + "\n")
    log(f"golden: {len(entries)} cases in {out_dir} "
        f"({sum(e['steps'] for e in entries)} steps), host outputs computed")
    return manifest


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m afsmc.golden", description=__doc__.split("\n")[0])
    ap.add_argument("--out", type=Path, default=paths.build_path("golden"))
    ap.add_argument("--host-runner", type=Path, default=paths.build_path("host/golden_runner"))
    ap.add_argument("--force", action="store_true", help="regenerate the input vectors")
    ap.add_argument("--quiet", action="store_true")
    a = ap.parse_args(argv)
    if not a.host_runner.exists():
        print(f"golden: host runner {a.host_runner} not found: run `make {a.host_runner}`",
              file=sys.stderr)
        return 2
    generate(a.out, a.host_runner, a.force, log=(lambda *_: None) if a.quiet else print)
    return 0


if __name__ == "__main__":
    sys.exit(main())
