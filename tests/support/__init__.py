"""What the tests share: the repository's layout (the package itself does not know it)."""

from __future__ import annotations

from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[2]
BUILD = REPO_ROOT / "build"
DEFAULT_BOARD_BIN = BUILD / "host" / "thruster-board"
