"""The VM's output reaches the host whole and in order (afsmc.vm._run_piped), also where the
host's stdout is a file: handed to QEMU directly, the guest's two ports each reopened that
file at offset 0 and wrote over earlier lines and over each other (issue 8)."""

from __future__ import annotations

import subprocess
import time

import pytest

from afsmc import vm

ENV = {"PATH": "/usr/bin:/bin"}
INTERLEAVED = "for i in 1 2 3 4 5; do echo out$i; echo err$i >&2; done; exit 3"


def test_stdout_and_stderr_lines_reach_a_log_file_whole_in_order_after_its_own_lines(tmp_path):
    log = tmp_path / "make-sil.log"
    with open(log, "w") as f:
        f.write("host line before the VM\n")
        f.flush()
        rc = vm._run_piped(["sh", "-c", INTERLEAVED], ENV, f, 10)
    assert rc == 3
    want = ["host line before the VM"] + [x for i in range(1, 6) for x in (f"out{i}", f"err{i}")]
    assert log.read_text().splitlines() == want


def test_a_silent_hung_guest_still_ends_at_the_timeout(tmp_path):
    t0 = time.monotonic()
    with open(tmp_path / "log", "w") as f, pytest.raises(subprocess.TimeoutExpired):
        vm._run_piped(["sh", "-c", "echo up; sleep 60"], ENV, f, 1.0)
    assert time.monotonic() - t0 < 10
    assert (tmp_path / "log").read_text() == "up\n"


def test_a_console_on_its_own_fd_reaches_the_sink_and_the_vm_s_own_output_its_log(tmp_path):
    # UML: the guest's console is fd 3 of linux.uml; the kernel's messages are on its stdout
    sink = tmp_path / "sink"
    log = tmp_path / "kernel.log"
    with open(sink, "w") as f:
        rc = vm._run_piped(["sh", "-c", "echo kernel noise; echo console line >&3; exit 5"],
                           ENV, f, 10, console_fd=3, log_path=log)
    assert rc == 5
    assert sink.read_text() == "console line\n"
    assert log.read_text() == "kernel noise\n"


def test_the_uml_memory_file_goes_to_dev_shm_only_where_all_of_it_fits(tmp_path):
    from afsmc import uml

    assert uml._bytes("1G") == 1 << 30 and uml._bytes("512M") == 512 << 20
    # far more than any /dev/shm: the scratch folder, on disk
    assert uml.tmpdir_env(tmp_path, "100000G") == {"TMPDIR": str(tmp_path)}
