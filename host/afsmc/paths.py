"""Where the build is: the ONE place the host package learns it.

The package never guesses the repository's layout from its own path and never runs make. The
build directory (what `make firmware` fills: the board binary, the host libraries, the
generated protocol files) is, in order:

1. `set_build_dir()` (the CLI's `--build DIR`),
2. the environment variable AFSMC_BUILD,
3. `build/` in the current working directory (where `make` puts it).

A missing file is a BuildMissing error that names the command that makes it."""

from __future__ import annotations

import os
from pathlib import Path

from afsmc.errors import UserError

ENV_VAR = "AFSMC_BUILD"
DEFAULT_DIR = "build"

_override: Path | None = None


class BuildMissing(UserError):
    """A build output the host needs is not there."""


def set_build_dir(path: str | Path | None) -> None:
    """Overrides the environment and the default (None: back to them). Also sets AFSMC_BUILD,
    so that processes this one starts (the VM's guest, a board) find the same build."""
    global _override
    _override = Path(path).resolve() if path is not None else None
    if _override is not None:
        os.environ[ENV_VAR] = str(_override)


def build_dir() -> Path:
    if _override is not None:
        return _override
    env = os.environ.get(ENV_VAR)
    if env:
        return Path(env).resolve()
    return (Path.cwd() / DEFAULT_DIR).resolve()


def build_path(relative: str | Path) -> Path:
    """A path inside the build (it may not exist)."""
    return build_dir() / relative


def require(relative: str | Path, make_target: str = "firmware") -> Path:
    """A path inside the build that must exist, else BuildMissing naming `make <target>`."""
    path = build_path(relative)
    if not path.exists():
        raise BuildMissing(f"{path} not found: run `make {make_target}` in the repository "
                           f"(or point {ENV_VAR} or --build at a build directory)")
    return path


# The build's outputs the host uses, by what they are.
BOARD_BIN = "host/thruster-board"
CORE_LIB = "host/libafsmc.so"
BOARD_LIB = "host/libthruster_board.so"
GENERATED = "generated"
PARAM_TABLE = "generated/parameters.json"
DBC = "generated/thruster_board.dbc"
MAVLINK_XML = "mavlink/xml/afsmc_board.xml"
MAVLINK_PYTHON = "mavlink/python"
IO_LIB = "host/libafsmc_io.so"
