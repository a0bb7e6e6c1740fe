"""The board layer and the core it links have no undefined behaviour on any path the board
tests take: the board-layer and pack/unpack tests, rerun against a -fsanitize=undefined build
that aborts on the first finding."""

from __future__ import annotations

import os
import subprocess
import sys

from support import REPO_ROOT

UBSAN_LIB = REPO_ROOT / "build" / "host" / "libthruster_board-ubsan.so"


def test_board_layer_tests_pass_under_ubsan_without_a_finding():
    subprocess.run(["make", "-s", "-C", str(REPO_ROOT), "board"], check=True, stdout=subprocess.DEVNULL)
    env = dict(os.environ, AFSMC_BOARD_LIB=str(UBSAN_LIB), UBSAN_OPTIONS="print_stacktrace=1")
    r = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                        str(REPO_ROOT / "tests" / "test_board_layer.py"),
                        str(REPO_ROOT / "tests" / "test_board_proto.py")],
                       capture_output=True, text=True, env=env, timeout=600, cwd=REPO_ROOT)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    assert "runtime error" not in r.stderr
    assert " passed" in r.stdout
