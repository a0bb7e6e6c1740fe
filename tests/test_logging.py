"""The package logs through `logging`: a command line's setup sends its records to stderr as
"afsmc: ..." lines at the level AFSMC_LOG names, to whatever sys.stderr is at that moment."""

from __future__ import annotations

import logging

import pytest

from afsmc import log


@pytest.fixture
def clean_logger():
    root = logging.getLogger("afsmc")
    saved = (root.level, root.propagate, list(root.handlers))
    root.handlers.clear()
    yield root
    root.level, root.propagate = saved[0], saved[1]
    root.handlers[:] = saved[2]


def test_setup_prints_the_package_records_as_prefixed_lines_on_stderr(clean_logger, capsys,
                                                                       monkeypatch):
    monkeypatch.delenv(log.ENV_VAR, raising=False)
    log.setup("afsmc")
    log.setup("afsmc")                         # idempotent: one handler, one line per record
    logging.getLogger("afsmc.vm").info("VM run took %.1f s", 3.25)
    logging.getLogger("afsmc.vm").debug("not shown at the default level")
    err = capsys.readouterr().err
    assert err == "afsmc: VM run took 3.2 s\n"


def test_afsmc_log_sets_the_level(clean_logger, capsys, monkeypatch):
    monkeypatch.setenv(log.ENV_VAR, "warning")
    log.setup("afsmc")
    logging.getLogger("afsmc.commands.sil").info("hidden")
    logging.getLogger("afsmc.commands.sil").error("figures of %s failed", "out/x")
    assert capsys.readouterr().err == "afsmc: figures of out/x failed\n"
    monkeypatch.setenv(log.ENV_VAR, "debug")
    log.setup("afsmc")
    logging.getLogger("afsmc.vm").debug("shown")
    assert capsys.readouterr().err == "afsmc: shown\n"
