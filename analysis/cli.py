"""The ``ratslam2`` command line.

Each module in :mod:`analysis.commands` contributes one subcommand through
``register(subparsers)``, which adds a parser whose ``func`` default takes the parsed arguments
and returns an exit code.

:func:`main` is the one place that turns failures into exit codes. Errors of the user's making or
of the machine's (a malformed or missing file, a module that does not import, a full disk, a
size too large to allocate) are printed in one line and exit with code 2; anything else is a bug,
printed in one line as an internal error with exit code 1. ``--debug`` shows the traceback.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys
import traceback
import warnings
import zipfile
import zlib

import analysis.commands

__all__ = ["main", "build_parser", "EXPECTED_ERRORS"]

#: Failures that are the user's input or the machine's state, not a bug: one line, exit 2.
#: (``ValueError`` covers parse errors of TOML, CSV, JSON and UTF-8; ``OSError`` a missing,
#: unreadable or unwritable path and a full disk; ``SyntaxError`` and ``ImportError`` an estimator
#: module that does not import.)
EXPECTED_ERRORS = (
    ValueError,
    OSError,
    ImportError,
    SyntaxError,
    MemoryError,
    EOFError,
    zipfile.BadZipFile,
    zlib.error,
)


class _OneLineParser(argparse.ArgumentParser):
    """An argument parser whose usage errors are one line (``--help`` still shows the usage)."""

    def error(self, message: str):  # type: ignore[override]
        text = " ".join(message.split())
        self.exit(2, f"ratslam2: error: {self.prog}: {text} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _OneLineParser(
        prog="ratslam2",
        description="RatSLAM 2.0 head to head with classic estimators on PyBullet scenarios.",
    )
    parser.add_argument(
        "--debug", action="store_true", help="show the traceback of an error (before COMMAND)"
    )
    parser.add_argument("--version", action="version", version=f"ratslam2 {_version()}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for info in sorted(pkgutil.iter_modules(analysis.commands.__path__), key=lambda m: m.name):
        module = importlib.import_module(f"analysis.commands.{info.name}")
        module.register(sub)
    return parser


def _version() -> str:
    """The installed package's version (``importlib.metadata``), or "unknown" without one."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("ratslam2")
    except PackageNotFoundError:
        return "unknown (not installed)"


def _one_line_warning(message, category, filename, lineno, line=None) -> str:
    return f"ratslam2: warning: {' '.join(str(message).split())}\n"


def main(argv: list[str] | None = None) -> int:
    warnings.formatwarning = _one_line_warning
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        code = args.func(args)
    except KeyboardInterrupt:
        print("ratslam2: interrupted; finished runs are kept, a re-run resumes", file=sys.stderr)
        return 130
    except EXPECTED_ERRORS as exc:
        _report(exc, "error", args.debug)
        return 2
    except Exception as exc:  # a bug: still one line, the traceback on request
        _report(exc, "internal error", args.debug)
        return 1
    return int(code or 0)


def _report(exc: BaseException, kind: str, debug: bool) -> None:
    if debug:
        traceback.print_exception(exc, file=sys.stderr)
    text = " ".join(str(exc).split())  # one line, whatever the exception held
    if not text or isinstance(exc, (MemoryError, EOFError, SyntaxError)):
        text = f"{type(exc).__name__}: {text}" if text else type(exc).__name__
    hint = "" if debug else " (run with --debug for the traceback)" if kind != "error" else ""
    print(f"ratslam2: {kind}: {text}{hint}", file=sys.stderr)


if __name__ == "__main__":
    sys.exit(main())
