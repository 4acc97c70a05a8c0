"""Command-line entry point: ``safeplan <command> ...``.

Each command lives in its own module ``safeplan.cli.<name>_cmd`` exposing
``add_arguments(parser)`` and ``run(args) -> int``; modules are imported only
when their command runs, so ``safeplan --help`` stays fast.

Exit codes shared by all commands: 0 ok, 1 unsafe / no path, 2 invalid input,
3 inconsistent data, unbounded pose or guaranteed bounds that do not close,
4 missing optional extra.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from safeplan.errors import (
    EnclosureError,
    InconsistentDataError,
    InvalidInputError,
    MissingExtraError,
    PlanningError,
    SafeplanError,
    UnboundedError,
)

__all__ = ["EXIT_EXTRA", "EXIT_INCONSISTENT", "EXIT_INVALID", "EXIT_OK", "EXIT_UNSAFE", "main"]

EXIT_OK = 0
EXIT_UNSAFE = 1
EXIT_INVALID = 2
EXIT_INCONSISTENT = 3
EXIT_EXTRA = 4

#: command name -> (module, one-line help)
COMMANDS: dict[str, tuple[str, str]] = {
    "demo": ("safeplan.cli.demo_cmd", "run the shipped default end to end"),
    "bounds": ("safeplan.cli.bounds_cmd", "nominal pose and pose-constraint extents"),
    "margin": ("safeplan.cli.margin_cmd", "directional margins of the scenario's object"),
    "check": ("safeplan.cli.check_cmd", "clearance check of the object in a scene"),
    "plan": ("safeplan.cli.plan_cmd", "plan a certified path for a task file"),
}


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="safeplan",
        description="Collision-safe motion planning under sensed object-pose uncertainty.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (module, help_text) in COMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        p.set_defaults(_module=module)
        importlib.import_module(module).add_arguments(p)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``safeplan`` command line; returns the process exit code."""
    parser = _parser()
    args = parser.parse_args(argv)
    if not getattr(args, "command", None):
        parser.print_help()
        return EXIT_INVALID
    module = importlib.import_module(args._module)
    try:
        return int(module.run(args))
    except InvalidInputError as exc:
        print(f"error: invalid input: {exc}", file=sys.stderr)
        return EXIT_INVALID
    except (InconsistentDataError, UnboundedError, EnclosureError) as exc:
        if isinstance(exc, InconsistentDataError):
            kind = "inconsistent data"
        elif isinstance(exc, UnboundedError):
            kind = "unbounded"
        else:
            kind = "pose bounds do not close"
        print(f"error: {kind}: {exc}", file=sys.stderr)
        return EXIT_INCONSISTENT
    except MissingExtraError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_EXTRA
    except PlanningError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_INVALID
    except SafeplanError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_INVALID
    except BrokenPipeError:  # output piped into e.g. `head`: not an error of ours
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_OK


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
