"""The ``hp115id`` command line (typer): one module per command group, each command parses
its flags, calls one task of :mod:`hp115id.app` and prints.

Exit codes: 0 success; 1 a computation that failed (an estimate that did not converge, failed
draws, grid points or stages, what was computed still written; a trim, an orbit or a branch
that Newton's method could not find, :class:`~hp115id.errors.ComputationError`); 2 a user's
mistake (bad flag, bad file, bad configuration). Both print one line ``hp115id: error: ...``
on stderr, never a traceback.

A command imports only its own group's module (:data:`COMMANDS`), and ``hp115id --version``
nothing but the version: start-up is most of a short command's time.
"""

from __future__ import annotations

import importlib
import os
import sys
from typing import Any

#: The command groups, one module each.
GROUPS = ("analysis", "estimate", "figures", "limitcycle", "model", "pipeline", "records")

#: Command -> the group module that defines it (``tests/test_cli.py`` checks this against the
#: commands the modules register).
COMMANDS = {
    "orbits": "analysis", "coupled-cycles": "analysis",
    "limit-cycle": "limitcycle", "oscillator": "limitcycle", "sweep": "limitcycle",
    "branch": "limitcycle", "extrapolate": "limitcycle", "coupling-study": "limitcycle",
    "uncertainty": "limitcycle",
    "estimate": "estimate", "model-support": "estimate", "validate": "estimate",
    "derivatives": "estimate", "calibrate": "estimate", "fit-static": "estimate",
    "predict-from-fits": "estimate",
    "figure": "figures", "report": "figures",
    "model": "model", "modes": "model", "plot-modes": "model",
    "run": "pipeline",
    "simulate": "records", "ingest": "records", "design-input": "records",
    "bundle-data": "records", "verify-data": "records",
}

__all__ = ["COMMANDS", "GROUPS", "app", "main", *GROUPS]


def load(args: list[str] | None = None) -> Any:
    """The typer app with the commands ``args`` names registered (every one when it names
    none it knows: ``--help``, a typo)."""
    from hp115id.cli.common import app

    name = next((a for a in args or [] if not a.startswith("-")), None)
    for group in ([COMMANDS[name]] if name in COMMANDS else GROUPS):
        importlib.import_module(f"hp115id.cli.{group}")
    return app


def main(argv: list[str] | None = None) -> None:
    """Entry point: run the app; user errors become one line on stderr and exit code 2.

    Figures are drawn off screen (``MPLBACKEND=Agg`` unless the environment says otherwise):
    the application chooses the backend, never the library at import."""
    args = sys.argv[1:] if argv is None else list(argv)
    if args == ["--version"]:
        from hp115id._version import __version__

        print(f"hp115id {__version__}")
        sys.exit(0)
    os.environ.setdefault("MPLBACKEND", "Agg")
    import typer
    from typer.exceptions import Abort, Exit, TyperException

    from hp115id.errors import ComputationError, HP115Error

    app = load(args)
    try:
        code = app(args=args, standalone_mode=False)  # an Exit comes back as its code
    except ComputationError as exc:
        typer.echo(f"hp115id: error: {exc}", err=True)
        sys.exit(1)
    except HP115Error as exc:
        typer.echo(f"hp115id: error: {exc}", err=True)
        sys.exit(2)
    except TyperException as exc:
        typer.echo(f"hp115id: error: {exc.format_message()}", err=True)
        sys.exit(2)
    except Abort:
        typer.echo("hp115id: aborted", err=True)
        sys.exit(130)
    except Exit as exc:
        sys.exit(exc.exit_code)
    sys.exit(code if isinstance(code, int) else 0)


def __getattr__(name: str) -> Any:
    """``hp115id.cli.app`` (every command registered) and the group modules, on first use."""
    if name == "app":
        return load()
    if name in GROUPS:
        return importlib.import_module(f"hp115id.cli.{name}")
    raise AttributeError(f"module 'hp115id.cli' has no attribute {name!r}")
