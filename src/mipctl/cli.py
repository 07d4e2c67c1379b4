"""Command-line interface: ``mipctl <command> ...``.

Each command lives in :mod:`mipctl.commands.<name>` with ``add_parser(subparsers)`` and
``run(args) -> int``.  Bad input prints one line on stderr and exits with code 2.
"""

from __future__ import annotations

import argparse
import importlib
import sys

__all__ = ["main", "UsageError", "COMMANDS"]

COMMANDS = ("simulate", "reproduce", "sweep", "compare", "animate", "plan")


class UsageError(ValueError):
    """Bad command-line input."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, exit 2, no usage dump
        raise UsageError(f"{self.prog}: {message}")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="mipctl", description="Mobile inverted pendulum: models, controllers, simulation.")
    from . import __version__

    parser.add_argument("--version", action="version", version=f"mipctl {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for name in COMMANDS:
        try:
            mod = importlib.import_module(f"mipctl.commands.{name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"mipctl.commands.{name}":
                continue
            raise
        p = mod.add_parser(sub)
        p.set_defaults(_run=mod.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    try:
        args = build_parser().parse_args(argv)
        return int(args._run(args) or 0)
    except (UsageError, ValueError, FileNotFoundError) as exc:
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        print(f"mipctl: error: {msg}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("mipctl: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
