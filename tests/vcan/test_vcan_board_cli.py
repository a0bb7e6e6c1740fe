"""The board binary on a kernel with SocketCAN: a missing interface is a clear error."""

from __future__ import annotations

import subprocess


def test_board_on_a_missing_interface_says_so_and_exits_1(board_bin, vcan0):
    r = subprocess.run([str(board_bin), "--can", "nosuchcan0"], capture_output=True, text=True,
                       timeout=30)
    assert r.returncode == 1 and "no CAN interface nosuchcan0" in r.stderr
