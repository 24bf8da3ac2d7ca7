"""``aeroride`` command line: one module per subcommand, errors as one line, never a traceback.

Each subcommand lives in its own module (``aeroride.cli.<name>``), which defines
``add_parser(subparsers)`` (it registers the parser and sets ``func``) and the function that
runs it, returning an exit code. :data:`COMMANDS` names the module and the one-line help of
every subcommand: ``aeroride --help`` lists them all from this table, and a command line
imports only the module of the subcommand it names, so that start-up does not pay for the
others' imports (matplotlib, the rig, the study machinery). Adding a subcommand is one line
in the table.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import os
import sys
from collections.abc import Sequence

# One BLAS thread for the command line's process, unless the user's environment says otherwise:
# its linear algebra is many small products (8x8 eigenproblems, 1025x9 by 9x8 FRF products per
# speed), on which BLAS threads only wait for each other (with two threads on a loaded 2-core
# machine a complex batched product took 0.4-0.9 s instead of 4-20 ms). Set before numpy loads.
if "numpy" not in sys.modules:
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from aeroride import __version__
from aeroride.errors import AeroRideError, AeroRideWarning
from aeroride.text import printable

COMMANDS: dict[str, tuple[str, str]] = {
    # name: (module, help); the help is the module's HELP (tests/cli/test_startup.py checks it)
    "check": ("aeroride.cli.check", "validate a car file and print its derived figures"),
    "static": (
        "aeroride.cli.static",
        "quasi-static speed sweep: ride heights, travels, bump stops, downforce",
    ),
    "analyze": (
        "aeroride.cli.analyze",
        "contact-load RMS on a rough road and the Road Holding Performance Index per circuit",
    ),
    "report": (
        "aeroride.cli.report",
        "write every figure, the analysis JSON and a self-contained HTML report",
    ),
    "study": (
        "aeroride.cli.study",
        "setup studies: RHPI of setup variations per circuit, ranked against the baseline",
    ),
    "rig": (
        "aeroride.cli.rig",
        "virtual seven-post rig: non-linear time-domain runs, rig indexes, linear vs non-linear",
    ),
    "optimise": (
        "aeroride.cli.optimise",
        "setup optimisation: the setup with the lowest RHPI for the circuits, within constraints",
    ),
    "correlate": (
        "aeroride.cli.correlate",
        "fit the static ride heights (and downforce) to a log's laser ride heights",
    ),
    "explore": (
        "aeroride.cli.explore",
        "explore setups interactively: a local page where every control re-analyses the car",
    ),
    "analyze-full": (
        "aeroride.cli.fullcar",
        "full car (roll, bars, two wheel tracks): contact-load RMS and RHPI per corner and axle",
    ),
    "lap": (
        "aeroride.cli.lap",
        "quasi-steady lap of a circuit: lap time, speed over distance, time at each speed",
    ),
}
"""Every subcommand: its name, the module that builds and runs it, and its one-line help."""

SUBCOMMANDS = tuple(COMMANDS)  # the names, in the order ``--help`` lists them

# commands that run many analyses in one process: the compiled kernel's start-up cost (numba's
# import and first call) is spread over them; every other command takes the numpy route
COMPILED_KERNEL_COMMANDS = frozenset({"study", "optimise"})


def chosen_command(argv: Sequence[str]) -> str | None:
    """The subcommand a command line names: its first argument that is not an option."""
    for arg in argv:
        if arg == "--":
            continue
        if not arg.startswith("-"):
            return arg
    return None


def _available(module: str) -> bool:
    """Whether a subcommand's module exists (a table line may come before its module)."""
    try:
        return importlib.util.find_spec(module) is not None
    except ModuleNotFoundError:
        return False


def build_parser(argv: Sequence[str] | None = None, *, every: bool = False):
    """The ``aeroride`` parser; the full parser of the subcommand ``argv`` names only.

    Parameters
    ----------
    argv : sequence of str, optional
        The command line (without the program name); None: ``sys.argv[1:]``.
    every : bool
        Build the full parser of every subcommand (imports all their modules).
    """
    argv = sys.argv[1:] if argv is None else argv
    chosen = chosen_command(argv)
    parser = argparse.ArgumentParser(
        prog="aeroride",
        description="Ride and aero-platform analysis of high-downforce race cars.",
    )
    parser.add_argument("--version", action="version", version=f"aeroride {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (module, help_text) in COMMANDS.items():
        if not _available(module):
            continue  # not built yet
        if every or name == chosen:
            importlib.import_module(module).add_parser(sub)
        else:  # listed by --help; never parsed (the command line names another one)
            sub.add_parser(name, help=help_text)
    return parser


def main(argv=None) -> int:
    """Run the command line; every expected failure is one line on stderr and a non-zero exit.

    Exit codes: 0 success, 1 an aeroride error (the message says what and where), 2 a usage
    error (argparse), 130 interrupted (Ctrl-C, also while the modules are still loading).
    aeroride's warnings print as one line, ``WARNING: <message>`` (as every command lists its
    own warnings), on stderr.
    """
    argv = sys.argv[1:] if argv is None else list(argv)
    try:
        cli_warnings()
        parser = build_parser(argv)
        args = parser.parse_args(argv)
        if not getattr(args, "func", None):
            parser.print_help()
            return 2
        return _run(args)
    except AeroRideError as e:
        _fail(str(e))
        return 1
    except ModuleNotFoundError as e:
        message = missing_extra_message(e, chosen_command(argv))
        if message is None:
            raise
        _fail(message)
        return 1
    except MemoryError:
        _fail("out of memory: use fewer speeds, setups or a narrower --band")
        return 1
    except KeyboardInterrupt:
        print("aeroride: interrupted", file=sys.stderr)
        return 130


WARNING_PREFIX = "WARNING: "  # as _common.print_warnings prints a command's own warnings
_CLI_SHOWS: list = []  # the display functions installed (one per process is enough)


def cli_warnings() -> None:
    """Show aeroride's Python warnings (a car file's plausibility warnings, ...) on stderr as
    one line with the prefix every command's warning list uses, ``WARNING: <message>``; other
    warnings keep the default display. Calling it again changes nothing."""
    import warnings

    default = warnings.showwarning
    if default in _CLI_SHOWS:
        return

    def show(message, category, filename, lineno, file=None, line=None):
        if isinstance(category, type) and issubclass(category, AeroRideWarning):
            text = " ".join(printable(part) for part in str(message).splitlines())
            print(WARNING_PREFIX + text, file=sys.stderr if file is None else file)
        else:
            default(message, category, filename, lineno, file, line)

    _CLI_SHOWS.append(show)
    warnings.showwarning = show


def missing_extra_message(error: ModuleNotFoundError, command: str | None) -> str | None:
    """The one line for an optional package that is not installed (None: not an optional one)."""
    from aeroride.cli._options import extra_message

    return extra_message(error.name or "", command)


def _run(args) -> int:
    """Run the parsed command: a single analysis on the numpy kernel, studies compiled."""
    from aeroride.core import _kernel

    if args.command in COMPILED_KERNEL_COMMANDS:
        return int(args.func(args) or 0)
    with _kernel.prefer("numpy"):
        return int(args.func(args) or 0)


def _fail(message: str) -> None:
    """One line on stderr, user strings escaped (no control or bidirectional characters)."""
    line = " ".join(printable(part) for part in str(message).splitlines())
    print(f"aeroride: error: {line}", file=sys.stderr)


if __name__ == "__main__":
    sys.exit(main())
