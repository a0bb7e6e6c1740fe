"""Both VM backends (afsmc.vm): User-mode Linux (afsmc.uml, the default where it runs) and the
QEMU guest (the fallback, AFSMC_VM=qemu). One boot runs a command where vcan0 exists, returns
its exit status, lets it write only into its rwdirs, hands its output to the host as plain
lines through a pipe (so progress is printed as lines, not as a terminal bar), and keeps the
kernel's own messages out of that output. Then the whole `make sil` path under UML."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from afsmc import uml, vm

needs_uml = pytest.mark.skipif(
    uml.unavailable_reason() is not None,
    reason=f"User-mode Linux cannot run here: {uml.unavailable_reason()}")


def _unavailable(backend: str) -> str | None:
    return uml.unavailable_reason() if backend == "uml" else vm._qemu_unavailable_reason()

ROOT = Path(__file__).resolve().parents[1]

GUEST = """
ip -o link show vcan0 | grep -q 'vcan0:.*UP' && echo "vcan0 up" || echo "no vcan0"
python3 -c 'import socket; s = socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW); s.bind(("vcan0",)); print("can socket ok")'
test -t 1 && echo "stdout is a terminal" || echo "stdout is not a terminal"
echo written > "$RW/inside.txt" && echo "rwdir writable"
touch "$RO/outside.txt" 2>/dev/null && echo "outside writable" || echo "outside read-only"
echo "env $AFSMC_IN_VM $AFSMC_VM_BACKEND"
exit 7
"""


@pytest.fixture(scope="module", params=["uml", "qemu"])
def booted(request, tmp_path_factory):
    backend = request.param
    reason = _unavailable(backend)
    if reason:
        pytest.skip(f"the {backend} VM cannot start here: {reason}")
    rw = tmp_path_factory.mktemp("rw")
    ro = tmp_path_factory.mktemp("ro")
    script = rw / "guest.sh"
    # the guest gets the environment afsmc.vm gives it, not the caller's: paths go in the script
    script.write_text(f"RW={rw}\nRO={ro}\n" + GUEST)
    r = subprocess.run([sys.executable, "-m", "afsmc.vm", "--rwdir", str(rw), "--", "sh",
                        str(script)], cwd=ROOT, capture_output=True, text=True, timeout=300,
                       env={**os.environ, vm.BACKEND_ENV: backend})
    return r, rw, ro, backend


def test_the_guest_runs_the_command_where_vcan0_is_up_and_returns_its_exit_status(booted):
    r, _, _, backend = booted
    assert r.returncode == 7, r.stdout + r.stderr
    assert "vcan0 up" in r.stdout and "can socket ok" in r.stdout, r.stdout
    assert f"env 1 {backend}" in r.stdout, r.stdout
    assert ("running in a VM (User-mode Linux" if backend == "uml"
            else "running in a VM (QEMU") in r.stderr


def test_the_guest_writes_into_its_rwdirs_and_nowhere_else(booted):
    r, rw, ro, backend = booted
    assert (rw / "inside.txt").read_text() == "written\n"
    assert not (ro / "outside.txt").exists(), r.stdout
    if backend == "uml":  # the host's /tmp itself, read-only (the QEMU guest has a tmpfs there)
        assert "outside read-only" in r.stdout, r.stdout


def test_the_command_output_is_a_pipe_so_progress_prints_lines_not_a_bar(booted):
    r, _, _, _ = booted
    assert "stdout is not a terminal" in r.stdout, r.stdout
    assert "\r" not in r.stdout  # the console's CR-LF translation is off


def test_the_kernel_messages_stay_out_of_the_command_output(booted):
    r, _, _, _ = booted
    for noise in ("SELinux", "ubd device", "reboot: System halted", "Kernel panic"):
        assert noise not in r.stdout + r.stderr, noise


BUNDLED = ROOT / "host" / "afsmc" / "scenarios" / "paper-known.toml"


@needs_uml
def test_sil_over_vcan_runs_its_cases_in_one_boot_and_the_host_ends_with_figures_and_table(tmp_path):
    # what `make sil` does where the kernel has no SocketCAN, on short cases: a case that fails
    # inside the VM (the firmware refuses tanh smoothing) is FAILED in the table even though
    # its folder holds the metrics of an earlier run, and the exit status says so
    tanh = tmp_path / "tanh.toml"
    tanh.write_text(BUNDLED.read_text().replace('smoothing = "sat"', 'smoothing = "tanh"')
                    .replace('name = "paper-known"', 'name = "tanh-case"'))
    out = tmp_path / "out"
    (out / "tanh-case").mkdir(parents=True)
    (out / "tanh-case" / "metrics.json").write_text('{"sil_mode": "lockstep", "u_sha256": "old"}')
    r = subprocess.run([sys.executable, "-m", "afsmc.cli", "sil", "paper-known", str(tanh),
                        "--transport", "vcan", "--duration", "0.5", "--out", str(out)],
                       cwd=ROOT, capture_output=True, text=True, timeout=600,
                       env={**os.environ, vm.BACKEND_ENV: "uml"})
    assert r.returncode == 1, r.stdout + r.stderr
    assert r.stderr.count("running in a VM (User-mode Linux") == 1, r.stderr
    rows = {line.split()[0]: line.split() for line in r.stdout.splitlines()
            if line.startswith(("paper-known ", "tanh-case "))}
    assert rows["paper-known"][1] == "vcan" and rows["paper-known"][-2:] == ["yes", "ok"], r.stdout
    tanh_row = next(line for line in r.stdout.splitlines() if line.startswith("tanh-case "))
    assert "FAILED: controller.smoothing" in tanh_row, r.stdout
    # the figures were drawn on the host, after the VM, from the trace the guest wrote
    for fig in ("depth.png", "control.png", "error.png", "disturbance.png"):
        assert (out / "paper-known" / fig).stat().st_size > 10_000, fig
    assert r.stdout.index("figures (depth") < r.stdout.index("case ")
    assert (out / "paper-known" / "bus.log").read_text().count("vcan0") > 250 * 6
