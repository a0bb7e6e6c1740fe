"""The host package finds the build through one setting (afsmc.paths) and never guesses the
repository's layout or runs make: a missing build is an error naming the command to run."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from afsmc import params, paths
from afsmc.transport.base import find_board_binary

PKG = Path(__file__).resolve().parents[1] / "host" / "afsmc"


def test_no_module_of_the_package_computes_the_repository_from_its_own_path_or_runs_make():
    for f in PKG.rglob("*.py"):
        text = f.read_text()
        assert not re.search(r"parents\[\d\]", text), f
        assert not re.search(r"""\[\s*["']make["']""", text), f


def test_the_build_is_the_cli_option_else_the_environment_else_build_in_the_working_dir(
        tmp_path, monkeypatch):
    monkeypatch.delenv(paths.ENV_VAR, raising=False)
    monkeypatch.chdir(tmp_path)
    assert paths.build_dir() == tmp_path / "build"
    monkeypatch.setenv(paths.ENV_VAR, str(tmp_path / "env"))
    assert paths.build_dir() == tmp_path / "env"
    try:
        paths.set_build_dir(tmp_path / "cli")
        assert paths.build_dir() == tmp_path / "cli"
    finally:
        paths.set_build_dir(None)
        monkeypatch.setenv(paths.ENV_VAR, str(tmp_path / "env"))
    assert paths.build_dir() == tmp_path / "env"


def test_a_missing_build_is_an_error_that_names_the_make_command(tmp_path, monkeypatch):
    monkeypatch.setenv(paths.ENV_VAR, str(tmp_path))
    monkeypatch.delenv("AFSMC_BOARD_BIN", raising=False)
    with pytest.raises(paths.BuildMissing, match=r"parameters.json not found: run `make generated`"):
        params.table()
    with pytest.raises(paths.BuildMissing, match=r"thruster-board not found: run `make board`"):
        find_board_binary()


def test_the_cli_with_a_build_option_that_has_no_build_says_which_command_makes_it(tmp_path):
    r = subprocess.run([sys.executable, "-m", "afsmc.cli", "--build", str(tmp_path), "sil",
                        "paper-known", "--transport", "mavlink-udp", "--out", str(tmp_path / "o")],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2, r.stderr
    assert f"{tmp_path}" in r.stderr and "run `make" in r.stderr
