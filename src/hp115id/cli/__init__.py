"""The ``hp115id`` command line (typer): one module per command group, each command parses
its flags, calls one task of :mod:`hp115id.app` and prints.

Exit codes: 0 success; 1 a computation that failed (an estimate that did not converge, failed
draws, grid points or stages, what was computed still written; a trim, an orbit or a branch
that Newton's method could not find, :class:`~hp115id.errors.ComputationError`); 2 a user's
mistake (bad flag, bad file, bad configuration). Both print one line ``hp115id: error: ...``
on stderr, never a traceback.
"""

from __future__ import annotations

import os
import sys

import typer
from typer.exceptions import Abort, Exit, TyperException

from hp115id._version import __version__
from hp115id.cli import analysis, estimate, figures, limitcycle, model, pipeline, records
from hp115id.cli.common import app
from hp115id.errors import ComputationError, HP115Error

__all__ = ["analysis", "app", "estimate", "figures", "limitcycle", "main", "model", "pipeline",
           "records"]


def _version(value: bool) -> None:
    if value:
        typer.echo(f"hp115id {__version__}")
        raise typer.Exit(0)


@app.callback()
def _root(version: bool = typer.Option(False, "--version", callback=_version,
                                       is_eager=True, help="Print the version and exit.")
          ) -> None:
    """Flight-test records to aerodynamic derivatives and Dutch-roll limit cycles (HP 115)."""


def main(argv: list[str] | None = None) -> None:
    """Entry point: run the app; user errors become one line on stderr and exit code 2.

    Figures are drawn off screen (``MPLBACKEND=Agg`` unless the environment says otherwise):
    the application chooses the backend, never the library at import."""
    os.environ.setdefault("MPLBACKEND", "Agg")
    try:
        code = app(args=argv, standalone_mode=False)  # an Exit comes back as its code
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
