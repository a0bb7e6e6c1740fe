"""The `afsmc` command. Each subcommand lives in its own module under afsmc.commands and
exposes `register(subparsers)`; adding a command is adding a module name to COMMANDS."""

from __future__ import annotations

import argparse
import importlib
import sys
import warnings
from collections.abc import Sequence

from afsmc import log, paths
from afsmc.errors import UserError

COMMANDS: tuple[str, ...] = ("sim", "paper", "compare", "sil", "laws", "pil", "campaign")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="afsmc", description=__doc__)
    parser.add_argument("--build", metavar="DIR", default=None,
                        help=f"the build directory (default: ${paths.ENV_VAR}, else ./build)")
    sub = parser.add_subparsers(dest="command", required=True)
    for name in COMMANDS:
        importlib.import_module(f"afsmc.commands.{name}").register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    # whole lines, in order, through pipes and the VM's console: a line is written when it ends
    for stream in (sys.stdout, sys.stderr):
        if hasattr(stream, "reconfigure"):
            stream.reconfigure(line_buffering=True)
    log.setup("afsmc")
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.build is not None:
        paths.set_build_dir(args.build)
    try:
        with warnings.catch_warnings():
            # a numerical warning (overflow, invalid value) is a result nobody should trust:
            # it stops the run with one line instead of printing a warning and going on
            warnings.simplefilter("error", RuntimeWarning)
            return int(args.func(args) or 0)
    except RuntimeWarning as exc:
        print(f"afsmc: error: numerical failure ({_one_line(str(exc))}): the run diverged",
              file=sys.stderr)
        return 2
    except UserError as exc:
        print(f"afsmc: error: {_one_line(str(exc))}", file=sys.stderr)
        return 2
    except OSError as exc:  # e.g. an --out folder that cannot be written
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"afsmc: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("afsmc: interrupted", file=sys.stderr)
        return 130


def _one_line(text: str) -> str:
    return " ".join(text.split())


if __name__ == "__main__":
    sys.exit(main())
