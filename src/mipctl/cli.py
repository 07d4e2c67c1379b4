"""Command-line interface: ``mipctl <command> ...``.

Each command lives in :mod:`mipctl.commands.<name>` with ``add_parser(subparsers)`` and
``run(args) -> int``.  Exit codes: 0 done, 1 the robot fell or the run diverged, 2 bad input
(a :class:`~mipctl.MipctlError` or an output that cannot be written: one line on stderr naming
the option, no traceback), 130 Ctrl-C, 143 SIGTERM; anything else is a bug of mipctl: its
traceback, a line asking to report it, and exit code 70.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import re
import signal
import sys
import threading
import traceback

from .commands import UsageError
from .errors import MipctlError, Terminated

__all__ = ["main", "UsageError", "COMMANDS", "build_parser"]

COMMANDS = ("simulate", "reproduce", "sweep", "compare", "animate", "export", "plan", "calibrate",
            "identify", "serve", "train")

#: a value that starts like a negative number ("-1,2,0", "-.5", "-inf"): never an option name
_NEGATIVE = re.compile(r"^-(\d|\.\d|inf\b|nan\b)", re.IGNORECASE)


class HelpFormatter(argparse.HelpFormatter):
    """Appends ``(default: X)`` to every option whose help does not already say its default."""

    def _get_help_string(self, action):
        text = action.help or ""
        if (not action.option_strings or "default" in text.lower() or action.default is None
                or action.default is argparse.SUPPRESS or isinstance(action.default, bool)):
            return text
        return text + " (default: %(default)s)"


class _Parser(argparse.ArgumentParser):
    def __init__(self, *args, **kwargs):
        kwargs.setdefault("formatter_class", HelpFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message: str):  # one line, exit 2, no usage dump
        raise UsageError(message)

    def parse_known_args(self, args=None, namespace=None):
        args = list(sys.argv[1:] if args is None else args)
        ns, extras = super().parse_known_args(self._join_negative_values(args), namespace)
        # an empty value (``--out "$UNSET"``) would otherwise mean the default or the current
        # directory without a word
        for action in self._actions:
            value = getattr(ns, action.dest, None)
            if isinstance(value, str) and not value.strip() and value != action.default:
                longs = [o for o in action.option_strings if o.startswith("--")] or action.option_strings
                name = longs[0] if longs else action.dest
                self.error(f"{name} {value!r}: must not be empty")
        return ns, extras

    def _join_negative_values(self, args: list[str]) -> list[str]:
        """``--x0 -1,2,...`` → ``--x0=-1,2,...`` for every option that takes one value: argparse
        would read a value that starts with a minus (and is not a single number) as an option."""
        out: list[str] = []
        i = 0
        while i < len(args):
            a = args[i]
            if a == "--":
                out.extend(args[i:])
                break
            action = self._option_string_actions.get(a)
            if action is None and a.startswith("--") and "=" not in a and self.allow_abbrev:
                hits = {act for opt, act in self._option_string_actions.items() if opt.startswith(a)}
                action = hits.pop() if len(hits) == 1 else None  # an unambiguous abbreviation
            if (action is not None and action.nargs is None and i + 1 < len(args)
                    and _NEGATIVE.match(args[i + 1])):
                out.append(f"{a}={args[i + 1]}")
                i += 2
                continue
            out.append(a)
            i += 1
        return out


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="mipctl", description="Mobile inverted pendulum: models, controllers, simulation.",
                     epilog="Exit status: 0 done; 1 the robot fell or the run diverged; 2 bad input "
                            "(one line on stderr naming the option); 130 Ctrl-C; 143 SIGTERM.")
    from ._version import __version__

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


def _one_line(exc: BaseException) -> str:
    msg = str(exc).strip()
    return msg.splitlines()[0] if msg else type(exc).__name__


def main(argv: list[str] | None = None) -> int:
    """Run ``mipctl`` with ``argv``; the exit code (0 done, 1 the robot fell or diverged, 2 bad
    input or an output that cannot be written, 70 a bug, 130 Ctrl-C, 143 SIGTERM)."""
    try:
        with _terminate_as_interrupt():
            args = build_parser().parse_args(argv)
            return int(args._run(args) or 0)
    except MipctlError as exc:  # bad input, named: one line
        print(f"mipctl: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    except OSError as exc:  # disk full, permissions, ...: after the checks made before the work
        where = f"{exc.filename}: " if getattr(exc, "filename", None) else ""
        print(f"mipctl: error: {where}{exc.strerror or _one_line(exc)}", file=sys.stderr)
        return 2
    except Terminated:
        print("mipctl: terminated", file=sys.stderr)
        return 143
    except KeyboardInterrupt:
        print("mipctl: interrupted", file=sys.stderr)
        return 130
    except Exception:  # anything else is a bug of mipctl: show it whole
        traceback.print_exc()
        print(f"mipctl: internal error (a bug in mipctl {_version()}): please report it with the command line "
              "and the traceback above", file=sys.stderr)
        return EXIT_BUG


#: exit code of an internal error (sysexits' EX_SOFTWARE)
EXIT_BUG = 70


@contextlib.contextmanager
def _terminate_as_interrupt():
    """SIGTERM raises :class:`~mipctl.errors.Terminated` while a command runs (main thread
    only; the previous handler is restored after)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        raise Terminated(f"signal {signum}")

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _version() -> str:
    from ._version import __version__

    return __version__


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
