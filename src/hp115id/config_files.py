"""Reading the project's TOML and JSON inputs with errors that name the file and the key."""

from __future__ import annotations

import json
import math
import tomllib
import typing
from pathlib import Path
from typing import Annotated, Any, TypeVar

from pydantic import (
    BaseModel,
    ConfigDict,
    Strict,
    ValidationError,
    ValidationInfo,
    field_validator,
)

from hp115id.errors import InputFileError


def _allows_bool(annotation: Any) -> bool:
    """Whether a field's type admits a boolean anywhere (``bool``, ``bool | None``, ...)."""
    if annotation is bool or annotation is Any:
        return True
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return True  # a nested model checks its own fields
    if typing.get_origin(annotation) is typing.Literal:
        return any(isinstance(choice, bool) for choice in typing.get_args(annotation))
    return any(_allows_bool(arg) for arg in typing.get_args(annotation))


def _has_bool(value: Any) -> bool:
    if isinstance(value, bool):
        return True
    if isinstance(value, dict):
        return any(_has_bool(v) for v in value.values())
    if isinstance(value, list | tuple):
        return any(_has_bool(v) for v in value)
    return False


class StrictModel(BaseModel):
    """Base of every configuration model: unknown keys refused, numbers finite (no inf or
    NaN), and a boolean never taken for a number (``S = true`` is not 1.0)."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    @field_validator("*", mode="before")
    @classmethod
    def _no_booleans_as_numbers(cls, value: Any, info: ValidationInfo) -> Any:
        field = cls.model_fields.get(info.field_name or "")
        if field is not None and not _allows_bool(field.annotation) and _has_bool(value):
            raise ValueError("a boolean (true/false) where a number or text is expected")
        return value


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


#: The tags of the model sections' union (never shown in an error's location).
LINEAR_TAG, NONLINEAR_TAG = "linear model", "nonlinear model"

#: A number as a file writes it: an integer or a float, never a boolean or a string
#: (``"0.1"`` is text, not 0.1).
Number = Annotated[float, Strict()]

M = TypeVar("M", bound=BaseModel)


def number(value: Any, where: str) -> float:
    """A finite number read from a file without a schema (an oscillator's terms, a sidecar's
    keys): an integer or a float, never a boolean or text; ``where`` names file and key."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise InputFileError(f"{where}: a number expected, not {json.dumps(value)}")
    if not math.isfinite(value):
        raise InputFileError(f"{where}: a finite number expected, not {value}")
    return float(value)


def integer(value: Any, where: str) -> int:
    """An integer read from a file without a schema (never a boolean, a float or text)."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise InputFileError(f"{where}: an integer expected, not {json.dumps(value)}")
    return int(value)


def validate(model: type[M], raw: Any, source: str | Path) -> M:
    """``model.model_validate(raw)``; the first error becomes ``FILE: key.path: message``."""
    try:
        return model.model_validate(raw)
    except ValidationError as exc:
        first = exc.errors()[0]
        where = ".".join(str(p) for p in first["loc"] if p not in (LINEAR_TAG, NONLINEAR_TAG)) \
            or "(top level)"
        more = f" (and {exc.error_count() - 1} more)" if exc.error_count() > 1 else ""
        raise InputFileError(f"{source}: {where}: {first['msg']}{more}") from None


def toml_text(data: dict[str, Any], header: str = "") -> str:
    """TOML for nested tables of numbers, strings, booleans and (nested) lists of them, which
    :func:`tomllib.loads` reads back to ``data`` exactly (floats as ``repr`` writes them).
    ``header`` becomes comment lines at the top."""
    lines = [f"# {line}".rstrip() for line in header.splitlines()]
    if lines:
        lines.append("")

    def value(v: Any, where: str) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, int | float):
            if v != v or v in (float("inf"), float("-inf")):
                raise ValueError(f"{where}: TOML has no finite form of {v!r}")
            return repr(float(v)) if isinstance(v, float) else str(v)
        if isinstance(v, str):
            return json.dumps(v, ensure_ascii=False)
        if isinstance(v, list | tuple):
            return "[" + ", ".join(value(x, where) for x in v) + "]"
        raise ValueError(f"{where}: cannot write a {type(v).__name__} to TOML")

    def table(d: dict[str, Any], path: list[str]) -> None:
        scalars = {k: v for k, v in d.items() if not isinstance(v, dict)}
        if path and (scalars or not d):
            lines.append("[" + ".".join(_key(p) for p in path) + "]")
        for k, v in scalars.items():
            lines.append(f"{_key(k)} = {value(v, '.'.join([*path, k]))}")
        if scalars:
            lines.append("")
        for k, v in d.items():
            if isinstance(v, dict):
                table(v, [*path, k])

    table(data, [])
    return "\n".join(lines).rstrip() + "\n"


def _key(name: str) -> str:
    return name if name.replace("_", "").replace("-", "").isalnum() else json.dumps(name)
