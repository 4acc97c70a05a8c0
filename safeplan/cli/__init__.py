"""Command-line entry point: ``safeplan <command> ...``.

Each command lives in its own module ``safeplan.cli.<name>_cmd`` exposing
``add_arguments(parser)`` and ``run(args) -> int``; modules are imported only
when their command runs, so ``safeplan --help`` stays fast.

Every command ends with one of these exit codes and, unless it is 0 or 1, one
line of explanation on stderr (never a traceback); docs/formats.md lists them too:

====  ==================================================================
0     ok (safe, certified path found)
1     unsafe / colliding, or no certified path
2     invalid input, or an output file or stdout that cannot be written
      (argparse usage errors also exit 2)
3     inconsistent data, unbounded pose, or guaranteed bounds that do not close
4     missing optional extra
70    internal error (a bug: please report) or out of memory / recursion depth
130   interrupted (Ctrl-C)
====  ==================================================================

A reader that stops reading (``safeplan bounds FILE | head``) is not an error:
the rest of the output is dropped and the command's own exit code stands.
``safeplan --traceback COMMAND ...`` adds the Python traceback to an internal error.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import traceback
import warnings
from collections.abc import Sequence

from safeplan.errors import (
    EnclosureError,
    InconsistentDataError,
    InvalidInputError,
    MissingExtraError,
    SafeplanError,
    SolverError,
    UnboundedError,
)

__all__ = [
    "EXIT_EXTRA",
    "EXIT_INCONSISTENT",
    "EXIT_INTERNAL",
    "EXIT_INTERRUPTED",
    "EXIT_INVALID",
    "EXIT_OK",
    "EXIT_UNSAFE",
    "main",
]

EXIT_OK = 0
EXIT_UNSAFE = 1
EXIT_INVALID = 2
EXIT_INCONSISTENT = 3
EXIT_EXTRA = 4
#: sysexits.h EX_SOFTWARE
EXIT_INTERNAL = 70
#: 128 + SIGINT, what shells report for a command stopped by Ctrl-C
EXIT_INTERRUPTED = 130

#: command name -> (module, one-line help)
COMMANDS: dict[str, tuple[str, str]] = {
    "demo": ("safeplan.cli.demo_cmd", "run the shipped default end to end"),
    "bounds": ("safeplan.cli.bounds_cmd", "nominal pose and pose-constraint extents"),
    "margin": ("safeplan.cli.margin_cmd", "directional margins of the scenario's object"),
    "check": ("safeplan.cli.check_cmd", "clearance check of the object in a scene"),
    "inflate": ("safeplan.cli.inflate_cmd", "write the inflated object for other stacks"),
    "plan": ("safeplan.cli.plan_cmd", "plan a certified path for a task file"),
    "view": ("safeplan.cli.view_cmd", "write a 3-D view (HTML) of a task, plan or scenario"),
}


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="safeplan",
        description="Collision-safe motion planning under sensed object-pose uncertainty.",
    )
    parser.add_argument(
        "--traceback",
        action="store_true",
        help="after an internal error, also print the Python traceback (for bug reports)",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (module, help_text) in COMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        p.set_defaults(_module=module)
        importlib.import_module(module).add_arguments(p)
    return parser


def _say(message: str) -> None:
    """Print one line on stderr; a closed or broken stderr is ignored (nothing else to tell)."""
    stream = sys.stderr
    if stream is None:
        return
    try:
        from safeplan.cli.output import one_line

        print(one_line(message), file=stream, flush=True)
    except OSError:
        pass


def _format_warning(message, category, filename, lineno, line=None) -> str:
    """A Python warning (numpy's overflow notices, ...) on one line, without its source."""
    from safeplan.cli.output import one_line

    return f"warning: {category.__name__}: {one_line(message)} ({filename}:{lineno})\n"


def _run(argv: Sequence[str] | None) -> int:
    """Parse ``argv`` and run the command; every error is turned into an exit code."""
    from safeplan.cli.output import OutputError

    args = None
    try:
        parser = _parser()
        args = parser.parse_args(argv)
        if not getattr(args, "command", None):
            parser.print_help()
            _say(f"error: no command given (one of: {', '.join(COMMANDS)})")
            return EXIT_INVALID
        module = importlib.import_module(args._module)
        return int(module.run(args))
    except OutputError as exc:
        _say(f"error: {exc}")
        return EXIT_INVALID
    except InvalidInputError as exc:
        _say(f"error: invalid input: {exc}")
        return EXIT_INVALID
    except (InconsistentDataError, UnboundedError, EnclosureError) as exc:
        if isinstance(exc, InconsistentDataError):
            kind = "inconsistent data"
        elif isinstance(exc, UnboundedError):
            kind = "unbounded"
        else:
            kind = "pose bounds do not close"
        _say(f"error: {kind}: {exc}")
        return EXIT_INCONSISTENT
    except MissingExtraError as exc:
        _say(f"error: {exc}")
        return EXIT_EXTRA
    except SolverError as exc:  # no proof either way: not the user's input, not a verdict
        _say(f"error: solver failure: {exc}")
        return EXIT_INTERNAL
    except SafeplanError as exc:  # PlanningError and any other of ours
        _say(f"error: {exc}")
        return EXIT_INVALID
    except RecursionError as exc:
        _say(
            f"error: recursion too deep: {exc} (an input file nested too deeply? "
            "if not, please report)"
        )
        return EXIT_INTERNAL
    except MemoryError:
        _say("error: out of memory: the problem is too large for this machine")
        return EXIT_INTERNAL
    except Exception as exc:  # a bug: one line instead of a traceback
        _say(f"error: internal error: {type(exc).__name__}: {exc} (please report)")
        if args is not None and args.traceback:
            traceback.print_exc()
        return EXIT_INTERNAL


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``safeplan`` command line; returns the process exit code.

    Args:
        argv: the arguments after ``safeplan`` (default: ``sys.argv[1:]``).

    Returns:
        One of the exit codes of the module docstring. Usage errors and ``--help``
        raise ``SystemExit`` (argparse's 2 and 0) as usual.
    """
    try:
        from safeplan.cli.output import guarded_stdout

        if sys.stdout is None:  # descriptor 1 was closed before the process started
            _say("error: cannot write stdout: it is closed")
            return EXIT_INVALID
        previous_format, warnings.formatwarning = warnings.formatwarning, _format_warning
        try:
            with guarded_stdout() as stdout:
                code = _run(argv)
        finally:
            warnings.formatwarning = previous_format
    except KeyboardInterrupt:
        _say("interrupted")
        return EXIT_INTERRUPTED
    if stdout.error is not None and code in (EXIT_OK, EXIT_UNSAFE):
        reason = stdout.error.strerror or stdout.error
        _say(f"error: cannot write stdout: {reason}")
        return EXIT_INVALID
    return code


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
