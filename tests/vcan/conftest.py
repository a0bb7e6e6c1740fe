"""Fixtures of the vcan group: a native SocketCAN interface (inside the VM where the kernel
has none, see tests/conftest.py), the board process on it, and a host link to it."""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

from afsmc import vm
from afsmc.transport.base import find_board_binary, start_board
from afsmc.transport.vcan import VcanLink

CHANNEL = "vcan0"


@pytest.fixture(scope="session")
def vcan0() -> str:
    vm.ensure_native_vcan(CHANNEL)
    return CHANNEL


@pytest.fixture(scope="session")
def board_bin():
    """Overrides tests/conftest.py's: inside the guest the host's build is used as it is
    (no make in the VM)."""
    return find_board_binary()


class Board:
    """The board process plus a host link to it."""

    def __init__(self, bin_path, channel, tmp_path, mode="lockstep"):
        self.link = VcanLink(channel, log_path=tmp_path / "bus.log")
        self.proc = start_board(self.link, bin_path, mode, tmp_path / "board.stderr", 10.0)

    def stop(self) -> int:
        self.link.close()
        return self.proc.stop()


@pytest.fixture
def board(board_bin, vcan0, tmp_path):
    b = Board(board_bin, vcan0, tmp_path)
    yield b
    alive = b.proc.alive()
    rc = b.stop()
    if alive:
        assert rc == 0, b.proc.stderr_text()


@pytest.fixture
def artifacts(request, tmp_path) -> Path:
    """A folder that outlives the test: inside the VM, next to the results the host reads back
    (build/vm-tests/<run>/artifacts/<test>), so the host can show the runs' figures."""
    res = os.environ.get("AFSMC_VM_RESULTS")
    if not res:
        return tmp_path
    d = Path(res).parent / "artifacts" / re.sub(r"[^A-Za-z0-9_.-]+", "_", request.node.name)
    d.mkdir(parents=True, exist_ok=True)
    return d
