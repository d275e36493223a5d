"""The pipeline-file reference, written from the pydantic models (every key, its type, its
default and what it means), so that it cannot fall behind the code."""

from __future__ import annotations

import inspect
import types
import typing
from pathlib import Path
from typing import Any

from pydantic import BaseModel

from hp115id.pipeline_config import PipelineConfig


def _type_name(annotation: Any) -> str:
    origin = typing.get_origin(annotation)
    if origin is typing.Annotated:  # a constrained or tagged type: the type itself
        return _type_name(typing.get_args(annotation)[0])
    if origin is typing.Literal:
        return " | ".join(repr(a) for a in typing.get_args(annotation))
    if origin in (types.UnionType, typing.Union):
        return " | ".join(_type_name(a) for a in typing.get_args(annotation))
    if origin is not None:
        args = ", ".join(_type_name(a) for a in typing.get_args(annotation))
        return f"{getattr(origin, '__name__', str(origin))}[{args}]"
    return getattr(annotation, "__name__", str(annotation)).replace("NoneType", "none")


def _models(annotation: Any, depth: int = 0) -> list[type[BaseModel]]:
    if depth > 4:  # recursive type aliases
        return []
    found = []
    for arg in (annotation, *typing.get_args(annotation)):
        if inspect.isclass(arg) and issubclass(arg, BaseModel):
            found.append(arg)
        elif arg is not annotation and typing.get_args(arg):
            found.extend(_models(arg, depth + 1))
    return found


def _default(field: Any) -> str:
    if field.is_required():
        return "required"
    value = field.default_factory() if field.default_factory is not None else field.default
    if isinstance(value, BaseModel):
        return "(the section's defaults)"
    return f"`{value!r}`".replace("|", "\\|")


def _section(model: type[BaseModel], path: str, lines: list[str], seen: set[str]) -> None:
    if path in seen:
        return
    seen.add(path)
    doc = inspect.cleandoc(model.__doc__ or "").replace("\n", " ")
    lines += [f"## `{path or '(top level)'}`", "", doc, "", "| key | type | default |",
              "| --- | --- | --- |"]
    nested = []
    for name, field in model.model_fields.items():
        kind = _type_name(field.annotation).replace(" | ", " or ")
        lines.append(f"| `{name}` | `{kind}` | {_default(field)} |")
        for sub in _models(field.annotation):
            container = typing.get_origin(field.annotation)
            suffix = ".NAME" if container is dict else "[]" if container is list else ""
            nested.append((sub, f"{path}.{name}{suffix}".lstrip(".")))
    lines.append("")
    for sub, sub_path in nested:
        _section(sub, sub_path, lines, seen)


def write_pipeline_reference(target: Path) -> None:
    """Every key of a pipeline file, section by section."""
    lines = ["Generated from the pydantic models of `hp115id.pipeline_config` and "
             "`hp115id.estimation.settings` when the documentation is built.", ""]
    _section(PipelineConfig, "", lines, set())
    target.parent.mkdir(parents=True, exist_ok=True)
    target.write_text("\n".join(lines) + "\n", encoding="utf-8")



def write_cli_reference(target: Path) -> None:
    """Every command of ``hp115id`` with its arguments and options, from the typer app."""
    import typer

    from hp115id.cli import app

    group = typer.main.get_command(app)
    lines = []
    for name, command in sorted(group.commands.items()):  # type: ignore[attr-defined]
        doc = inspect.cleandoc(command.help or "").replace("\n", " ")
        lines += [f"## `hp115id {name}`", "", doc, "", "| argument or option | help | default |",
                  "| --- | --- | --- |"]
        for param in command.params:
            flags = ", ".join(f"`{o}`" for o in param.opts) if param.param_type_name == \
                "option" else f"`{param.name.upper()}`"
            if getattr(param, "is_flag", False) and param.secondary_opts:
                flags += ", " + ", ".join(f"`{o}`" for o in param.secondary_opts)
            text = (getattr(param, "help", None) or "").replace("|", "\\|")
            default = param.default if param.default not in (None, False, ()) else ""
            default = getattr(default, "value", default)
            shown = f"`{default}`" if default != "" else ""
            if param.required:
                shown = "required"
            lines.append(f"| {flags} | {text} | {shown} |")
        lines.append("")
    target.parent.mkdir(parents=True, exist_ok=True)
    target.write_text("\n".join(lines) + "\n", encoding="utf-8")
