"""The MAVLink adapter, its framing and signing, and the board layer have no memory error and
no undefined behaviour on any path the in-process MAVLink tests take: those tests, rerun
against a -fsanitize=address,undefined build that aborts on the first finding. A byte read
past a payload leaves the frames on the wire unchanged (MAVLink 2 trims the payload), so only
a sanitizer sees it."""

from __future__ import annotations

import os
import subprocess
import sys

from support import REPO_ROOT

ASAN_LIB = REPO_ROOT / "build" / "host" / "libafsmc_mav_inproc-asan.so"


def test_in_process_mavlink_tests_pass_under_asan_and_ubsan_without_a_finding(tmp_path):
    subprocess.run(["make", "-s", "-C", str(REPO_ROOT), str(ASAN_LIB.relative_to(REPO_ROOT))],
                   check=True, stdout=subprocess.DEVNULL)
    libasan = subprocess.run(["gcc", "-print-file-name=libasan.so"], capture_output=True,
                             text=True, check=True).stdout.strip()
    assert os.path.isabs(libasan), f"gcc does not know libasan.so ({libasan!r})"
    # Python itself is not instrumented: ASan's runtime must come first (LD_PRELOAD), and
    # the interpreter's own allocations at exit are not leaks to report. The reports go to
    # files: pytest's capture of fd 2 would swallow them when the first finding ends the run.
    log = tmp_path / "san"
    env = dict(os.environ, AFSMC_MAV_INPROC_LIB=str(ASAN_LIB), LD_PRELOAD=libasan,
               ASAN_OPTIONS=f"detect_leaks=0:halt_on_error=1:log_path={log}",
               UBSAN_OPTIONS=f"print_stacktrace=1:halt_on_error=1:log_path={log}")
    r = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                        str(REPO_ROOT / "tests" / "test_mavlink_inproc.py"),
                        str(REPO_ROOT / "tests" / "test_mavlink_inproc_messages.py")],
                       capture_output=True, text=True, env=env, timeout=600, cwd=REPO_ROOT)
    reports = "".join(f.read_text(errors="replace") for f in sorted(tmp_path.glob("san*")))
    assert reports == "", reports[:4000]
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    assert " passed" in r.stdout and " failed" not in r.stdout
