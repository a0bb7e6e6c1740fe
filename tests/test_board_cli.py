"""The board binary's and `afsmc sil`'s command lines: errors a user can make are reported in
one line with a non-zero status, before any VM is booted."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from afsmc import vm


def run(*argv, timeout=60):
    return subprocess.run([*map(str, argv)], capture_output=True, text=True, timeout=timeout)


def test_board_without_a_link_is_a_usage_error(board_bin):
    r = run(board_bin)
    assert r.returncode == 2 and "exactly one link" in r.stderr


def test_board_with_an_unknown_option_is_a_usage_error(board_bin):
    r = run(board_bin, "--can", "vcan0", "--fast")
    assert r.returncode == 2 and "unknown argument --fast" in r.stderr


@pytest.mark.parametrize("value", ["-1", "10001", "5x", "", "1e3", "99999999999999999999"])
def test_board_refuses_a_spin_that_is_not_whole_microseconds_up_to_10_ms(board_bin, value):
    r = run(board_bin, "--can", "vcan0", "--lockstep", "--spin-us", value)
    assert r.returncode == 2 and f"--spin-us {value}: want whole microseconds, 0 to 10000" in r.stderr


def test_board_refuses_a_spin_in_realtime(board_bin):
    r = run(board_bin, "--can", "vcan0", "--realtime", "--spin-us", "50")
    assert r.returncode == 2 and "--spin-us is for --lockstep" in r.stderr


def test_board_lists_its_parameter_table_as_json(board_bin):
    table = json.loads(run(board_bin, "--list-params").stdout)
    assert [p["index"] for p in table] == list(range(len(table)))
    wdg = next(p for p in table if p["name"] == "BRD_WDG_US")
    assert wdg["default"] == 20000 and wdg["min"] <= 20000 <= wdg["max"]


def test_board_on_a_kernel_without_socketcan_says_so(board_bin):
    if vm.socketcan_supported():
        pytest.skip("this kernel has SocketCAN: the error path cannot be reached here")
    r = run(board_bin, "--can", "vcan0")
    assert r.returncode == 1 and "no SocketCAN" in r.stderr


def test_sil_refuses_a_bad_duration_before_booting_anything():
    r = run(sys.executable, "-m", "afsmc.cli", "sil", "paper-known", "--duration", "-1")
    assert r.returncode == 2 and "--duration" in r.stderr
    assert "VM" not in r.stderr


def test_sil_refuses_an_unknown_scenario_key_before_booting_anything():
    r = run(sys.executable, "-m", "afsmc.cli", "sil", "paper-known", "--set", "controller.nope=1")
    assert r.returncode == 2 and "nope" in r.stderr
    assert "VM" not in r.stderr
