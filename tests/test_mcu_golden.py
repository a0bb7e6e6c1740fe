"""Golden vectors bit-exact across targets: the Cortex-M0+, M3 and M4 builds of the core, run
under qemu-system-arm, compute exactly the words the host build computes, on the paper
scenarios' closed-loop states, on saturating edge cases and on refused parameter sets."""

from __future__ import annotations

import ctypes
import shutil
import subprocess
from pathlib import Path

import pytest

from afsmc import golden

ROOT = Path(__file__).resolve().parents[1]
BUILD = ROOT / "build"
HOST_RUNNER = BUILD / "host" / "golden_runner"
GOLDEN = BUILD / "golden"

needs_qemu = pytest.mark.skipif(
    shutil.which("qemu-system-arm") is None or shutil.which("arm-none-eabi-gcc") is None,
    reason="qemu-system-arm or arm-none-eabi-gcc not installed (scripts/install-system-deps.sh)")


def elf(target: str) -> Path:
    return BUILD / target / "golden_runner.elf"


@pytest.fixture(scope="module")
def manifest() -> dict:
    targets = [str(HOST_RUNNER.relative_to(ROOT))]
    if shutil.which("arm-none-eabi-gcc"):
        targets += [str(elf(t).relative_to(ROOT)) for t in golden.MCU_TARGETS]
    proc = subprocess.run(["make", "-s", "-C", str(ROOT), *targets], capture_output=True, text=True)
    assert proc.returncode == 0, f"make failed:\n{proc.stdout[-3000:]}{proc.stderr[-3000:]}"
    return golden.generate(GOLDEN, HOST_RUNNER, log=lambda *_: None)


def cases(manifest: dict) -> dict[str, dict]:
    return {c["name"]: c for c in manifest["cases"]}


def test_golden_set_covers_paper_runs_edges_and_refusals(manifest):
    by_name = cases(manifest)
    for name in ("paper-known", "paper-uncertain", "smc-paper-known", "edge-grid",
                 "edge-physical", "edge-random32", "adapt-saturate", "s-sweep"):
        assert name in by_name, f"golden case {name} missing"
    assert by_name["paper-known"]["steps"] == 50000
    assert by_name["paper-uncertain"]["steps"] == 50000
    # Every saturation counter of the firmware fires somewhere in the set...
    n_sat = len(by_name["paper-known"]["sat_events"])
    total = [sum(c["sat_events"][k] for c in manifest["cases"]) for k in range(n_sat)]
    assert all(n > 0 for n in total), f"saturation counters never exercised: {total}"
    # ...but never on the paper runs (their states are in range).
    for name in ("paper-known", "paper-uncertain"):
        assert sum(by_name[name]["sat_events"]) == 0, by_name[name]["sat_events"]
    # Each refusal gives its own status; the runner then runs no step.
    refused = {c["status"] for c in manifest["cases"] if c["name"].startswith("refuse-")}
    assert refused == set(range(2, 15))
    assert all(c["steps_run"] == 0 for c in manifest["cases"] if c["name"].startswith("refuse-"))


def test_host_runner_computes_what_the_ctypes_library_computes(manifest):
    """The host runner (firmware/mcu/runner.c) and the in-process binding (FixedController over
    build/host/libafsmc.so) are two builds of one core: same words on every output field."""
    from afsmc.firmware import FixedController, RawInput, RawParams
    from afsmc.firmware.lib import SAT_NAMES

    for name in ("paper-uncertain", "edge-grid", "adapt-saturate"):
        raw = (GOLDEN / f"{name}.vec").read_bytes()
        words, inputs = decode_vectors(raw)
        p = RawParams(*words[:10], tuple(words[10:17]), words[17], words[18])
        ctl = FixedController.from_raw(p)
        expected = golden.decode_output((GOLDEN / f"{name}.host.out").read_bytes())
        for k, row in enumerate(inputs[:20000]):
            o = ctl.step_raw(RawInput(*row))
            got = tuple(int(getattr(o, f)) for f in golden.OUT_FIELDS)
            assert got == expected.rows[k], f"{name} step {k}: ctypes {got} != runner {expected.rows[k]}"
        if len(inputs) <= 20000:
            assert tuple(ctl.sat_events()[n] for n in SAT_NAMES) == expected.sat_events


def decode_vectors(data: bytes) -> tuple[list[int], list[tuple[int, ...]]]:
    import struct
    magic, version, n_params, n = struct.unpack("<4I", data[:16])
    assert magic == golden.IN_MAGIC and version == golden.VERSION
    w = struct.unpack(f"<{n_params + 5 * n}i", data[16:])
    params = list(w[:n_params])
    params[9] &= 0xFFFFFFFF
    params[18] &= 0xFFFFFFFF
    return params, [tuple(w[n_params + 5 * k: n_params + 5 * k + 5]) for k in range(n)]


@needs_qemu
@pytest.mark.parametrize("target", golden.MCU_TARGETS)
def test_target_output_is_bit_exact_with_host_on_every_golden_case(manifest, target, tmp_path):
    mismatches = []
    for case in manifest["cases"]:
        out = tmp_path / f"{case['name']}.out"
        console = golden.run_qemu(target, elf(target), GOLDEN / case["vec"], out)
        got = out.read_bytes()
        want = (GOLDEN / case["host_out"]).read_bytes()
        if got != want:
            try:
                why = golden.first_difference(golden.decode_output(want), golden.decode_output(got))
            except ValueError as exc:
                why = f"unreadable output: {exc}"
            mismatches.append(f"{case['name']}: {why}")
            continue
        assert f"fnv1a={golden.decode_output(got).fnv1a:08x}" in console
        assert golden.u_sha256(golden.decode_output(got).thrust_words) == case["u_sha256"]
    assert not mismatches, f"{target} differs from the host:\n" + "\n".join(mismatches)


def test_comparison_detects_a_single_flipped_bit(manifest):
    """The equality above can fail: one flipped bit in one thrust word is found and located."""
    data = bytearray((GOLDEN / "paper-known.host.out").read_bytes())
    ref = golden.decode_output(bytes(data))
    k = 31337
    offset = 4 * (7 + k * golden.OUT_WORDS)
    data[offset] ^= 0x01
    data[-4:] = golden.fnv1a(bytes(data[:-4])).to_bytes(4, "little")
    bad = golden.decode_output(bytes(data))
    assert golden.first_difference(ref, bad) == (
        f"step {k}: thrust_uN {ref.rows[k][0]} != {bad.rows[k][0]}")
    assert golden.u_sha256(ref.thrust_words) != golden.u_sha256(bad.thrust_words)


def test_output_with_a_wrong_checksum_is_rejected(manifest):
    data = bytearray((GOLDEN / "edge-grid.host.out").read_bytes())
    data[100] ^= 0x80
    with pytest.raises(ValueError, match="FNV-1a"):
        golden.decode_output(bytes(data))


def test_u_sha256_is_sha256_over_little_endian_int32_thrust_words():
    import hashlib
    assert golden.u_sha256([1, -1]) == hashlib.sha256(
        b"\x01\x00\x00\x00\xff\xff\xff\xff").hexdigest()
    assert ctypes.sizeof(ctypes.c_int32) == 4


@needs_qemu
def test_target_runner_refuses_a_truncated_vector_file(manifest, tmp_path):
    data = (GOLDEN / "paper-known.vec").read_bytes()
    short = tmp_path / "short.vec"
    short.write_bytes(data[: 16 + 4 * golden.PARAM_WORDS + 20 * 10 + 7])
    with pytest.raises(RuntimeError, match="qemu exit 2: .*input ends early"):
        golden.run_qemu("cortex-m3", elf("cortex-m3"), short, tmp_path / "short.out")
    wrong = tmp_path / "wrong.vec"
    wrong.write_bytes(b"XXXX" + data[4:])
    with pytest.raises(RuntimeError, match="qemu exit 2: .*bad input header"):
        golden.run_qemu("cortex-m0plus", elf("cortex-m0plus"), wrong, tmp_path / "wrong.out")
