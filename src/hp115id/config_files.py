"""Reading the project's TOML and JSON inputs with errors that name the file and the key."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path
from typing import Any, TypeVar

from pydantic import BaseModel, ValidationError

from hp115id.errors import InputFileError


def _text(source: Path, what: str) -> str:
    try:
        return source.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputFileError(f"{source}: {what} file not found") from None
    except (UnicodeDecodeError, IsADirectoryError, PermissionError) as exc:
        raise InputFileError(f"{source}: cannot read {what} file ({exc})") from None


def read_toml(path: str | Path, what: str) -> dict[str, Any]:
    """A TOML file as a dict; ``what`` names the kind of file in messages."""
    source = Path(path)
    try:
        return tomllib.loads(_text(source, what))
    except tomllib.TOMLDecodeError as exc:
        raise InputFileError(f"{source}: not valid TOML: {exc}") from None


def read_json(path: str | Path, what: str) -> Any:
    """A JSON file; ``what`` names the kind of file in messages."""
    source = Path(path)
    try:
        return json.loads(_text(source, what))
    except json.JSONDecodeError as exc:
        raise InputFileError(f"{source}, line {exc.lineno}: not a valid {what} JSON file "
                             f"({exc.msg})") from None


M = TypeVar("M", bound=BaseModel)


def validate(model: type[M], raw: Any, source: str | Path) -> M:
    """``model.model_validate(raw)``; the first error becomes ``FILE: key.path: message``."""
    try:
        return model.model_validate(raw)
    except ValidationError as exc:
        first = exc.errors()[0]
        where = ".".join(str(p) for p in first["loc"]) or "(top level)"
        more = f" (and {exc.error_count() - 1} more)" if exc.error_count() > 1 else ""
        raise InputFileError(f"{source}: {where}: {first['msg']}{more}") from None
