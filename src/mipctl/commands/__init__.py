"""CLI commands, one module each (see :mod:`mipctl.cli`): ``add_parser(subparsers)`` and
``run(args) -> int``; bad input raises :class:`UsageError` (one line, exit code 2)."""

from ..errors import UsageError

__all__ = ["UsageError"]
