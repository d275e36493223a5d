"""What every result object of hp115id has in common: JSON that round-trips exactly.

A result object (``LimitCycles``, ``AlphaSweep``, ``EstimationResult``, ``StaticFits``, ...)
derives from :class:`Result` and provides

- ``to_dict()``: the JSON object the CLI prints (its keys are a contract of the CLI);
- ``to_frame()``: a :class:`pandas.DataFrame` a person can read;
- ``plot(ax=None)``: a :class:`matplotlib.figure.Figure` (never ``show``).

From this base it gets ``to_json(path)`` and ``ClassName.read(path)``. The file holds the
contract keys of ``to_dict()`` for people and other tools, and under ``"hp115id_result"`` the
whole object in a tagged form (floats as Python writes them, which read back bit for bit;
arrays with their dtype and shape; complex numbers; data frames column by column), so that
``read`` rebuilds an object equal to the one written.

Only classes of this package are rebuilt from a file: a tag naming any other module is refused.
"""

from __future__ import annotations

import dataclasses
import enum
import importlib
import json
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
import pandas as pd

from hp115id.errors import InputFileError
from hp115id.io import indented_json, write_text_atomic

FORMAT_KEY = "hp115id_result"
FORMAT_VERSION = 1
R = TypeVar("R", bound="Result")


class Result:
    """Base of the result objects: ``to_json``/``read`` from ``to_dict`` and the fields."""

    def to_dict(self) -> dict[str, Any]:  # pragma: no cover - every result overrides it
        """The contract JSON object (what the CLI prints)."""
        raise NotImplementedError

    def to_frame(self) -> pd.DataFrame:  # pragma: no cover - every result overrides it
        """A table of the result."""
        raise NotImplementedError

    def file_dict(self) -> dict[str, Any]:
        """The keys a result file holds beside the exact state (``to_dict()`` by default)."""
        return self.to_dict()

    def to_json(self, path: str | Path | None = None) -> str:
        """The result as JSON text; written atomically to ``path`` when given.

        Parameters
        ----------
        path : str or Path, optional
            Destination file; its parent folders are created.

        Returns
        -------
        str
            The JSON text (the contract keys plus ``"hp115id_result"``, the exact state).
        """
        contract = self.file_dict()
        payload = {k: contract[k] for k in sorted(contract)}  # the contract keys by name;
        payload[FORMAT_KEY] = {                               # the state in its own order
            "type": f"{type(self).__module__}:{type(self).__qualname__}",
            "version": FORMAT_VERSION, "state": encode(self)}
        text = indented_json(payload, default=json_default) + "\n"
        if path is not None:
            write_text_atomic(path, text)
        return text

    @classmethod
    def read(cls: type[R], path: str | Path) -> R:
        """A result written by :meth:`to_json` (or by the CLI's ``--out``).

        Raises
        ------
        hp115id.errors.InputFileError
            When the file is missing, not JSON, or holds another kind of result.
        """
        source = Path(path)
        try:
            data = json.loads(source.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise InputFileError(f"{source}: not found (run the stage that writes it)") \
                from None
        except (OSError, UnicodeDecodeError) as exc:
            raise InputFileError(f"{source}: cannot read ({exc})") from None
        except json.JSONDecodeError as exc:
            raise InputFileError(f"{source}, line {exc.lineno}: not JSON ({exc.msg})") \
                from None
        return cls.from_json_object(data, str(source))

    @classmethod
    def from_json_object(cls: type[R], data: Any, where: str = "result") -> R:
        """Rebuild from the parsed JSON of :meth:`to_json`."""
        block = data.get(FORMAT_KEY) if isinstance(data, dict) else None
        if not isinstance(block, dict) or "state" not in block:
            raise InputFileError(f"{where}: not an hp115id result file (no "
                                 f"{FORMAT_KEY!r}; write it with {cls.__name__}.to_json)")
        obj = decode(block["state"], where)
        if not isinstance(obj, cls):
            raise InputFileError(f"{where}: holds a {type(obj).__name__}, not a "
                                 f"{cls.__name__}")
        return obj


def json_default(value: Any) -> Any:
    """``json.dumps`` fallback for the contract keys (numpy scalars, arrays, paths)."""
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, Path):
        return str(value)
    if isinstance(value, complex):
        return [value.real, value.imag]
    raise TypeError(f"not JSON-serialisable: {type(value).__name__}")


# ------------------------------------------------------------------- the tagged form
def encode(value: Any) -> Any:
    """A JSON-ready, tagged form of ``value`` that :func:`decode` turns back into it."""
    if value is None or isinstance(value, bool | int | str):
        return value
    if isinstance(value, float):
        return value
    if isinstance(value, enum.Enum):
        return encode(value.value)
    if isinstance(value, complex):
        return {"__complex__": [value.real, value.imag]}
    if isinstance(value, np.generic):
        return encode(value.item())
    if isinstance(value, np.ndarray):
        return _encode_array(value)
    if isinstance(value, pd.DataFrame):
        return _encode_frame(value)
    if isinstance(value, Path):
        return {"__path__": str(value)}
    if isinstance(value, tuple):
        return {"__tuple__": [encode(v) for v in value]}
    if isinstance(value, list):
        return [encode(v) for v in value]
    if isinstance(value, dict):
        if all(isinstance(k, str) for k in value):
            return {"__dict__": {k: encode(v) for k, v in value.items()}}
        return {"__items__": [[encode(k), encode(v)] for k, v in value.items()]}
    if isinstance(value, np.polynomial.Polynomial):
        return {"__polynomial__": encode(value.coef)}
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return _encode_dataclass(value)
    if hasattr(value, "model_dump") and type(value).__module__.startswith("hp115id."):
        return {"__model__": _class_name(type(value)), "data": value.model_dump(mode="json")}
    raise TypeError(f"cannot store a {type(value).__name__} in a result file")


def decode(data: Any, where: str = "result") -> Any:
    """Inverse of :func:`encode`."""
    if isinstance(data, list):
        return [decode(v, where) for v in data]
    if not isinstance(data, dict):
        return data
    if "__complex__" in data:
        re, im = data["__complex__"]
        return complex(re, im)
    if "__array__" in data:
        return _decode_array(data)
    if "__frame__" in data:
        return _decode_frame(data["__frame__"], where)
    if "__path__" in data:
        return Path(data["__path__"])
    if "__tuple__" in data:
        return tuple(decode(v, where) for v in data["__tuple__"])
    if "__dict__" in data:
        return {k: decode(v, where) for k, v in data["__dict__"].items()}
    if "__items__" in data:
        return {decode(k, where): decode(v, where) for k, v in data["__items__"]}
    if "__polynomial__" in data:
        return np.polynomial.Polynomial(decode(data["__polynomial__"], where))
    if "__dataclass__" in data:
        return _decode_dataclass(data, where)
    if "__model__" in data:
        return _class(data["__model__"], where).model_validate(data["data"])
    raise InputFileError(f"{where}: unknown entry in the result state ({sorted(data)})")


def _encode_array(a: np.ndarray) -> dict[str, Any]:
    if np.iscomplexobj(a):
        flat: list[Any] = [[float(z.real), float(z.imag)] for z in a.ravel()]
    elif a.dtype.kind == "O":
        flat = [encode(v) for v in a.ravel()]
    else:
        flat = a.ravel().tolist()
    return {"__array__": flat, "dtype": "object" if a.dtype.kind == "O" else a.dtype.str,
            "shape": list(a.shape)}


def _decode_array(data: dict[str, Any]) -> np.ndarray:
    dtype = np.dtype(object) if data["dtype"] == "object" else np.dtype(data["dtype"])
    flat = data["__array__"]
    if dtype.kind == "c":
        values = np.array([complex(re, im) for re, im in flat], dtype=dtype)
    elif dtype.kind == "O":
        values = np.empty(len(flat), dtype=object)
        values[:] = [decode(v) for v in flat]
    else:
        values = np.array(flat, dtype=dtype)
    return values.reshape(data["shape"])


def _encode_frame(frame: pd.DataFrame) -> dict[str, Any]:
    return {"__frame__": {
        "columns": [encode(c) for c in frame.columns],
        "index": _encode_array(frame.index.to_numpy()), "index_name": frame.index.name,
        "data": [_encode_array(frame[c].to_numpy()) for c in frame.columns]}}


def _decode_frame(data: dict[str, Any], where: str) -> pd.DataFrame:
    columns = [decode(c, where) for c in data["columns"]]
    frame = pd.DataFrame({i: _decode_array(col) for i, col in enumerate(data["data"])},
                         index=pd.Index(_decode_array(data["index"]), name=data["index_name"]))
    frame.columns = pd.Index(columns)
    return frame


def _class_name(cls: type) -> str:
    return f"{cls.__module__}:{cls.__qualname__}"


def _encode_dataclass(value: Any) -> dict[str, Any]:
    fields = {f.name: encode(getattr(value, f.name)) for f in dataclasses.fields(value)}
    return {"__dataclass__": _class_name(type(value)), "fields": fields}


def _class(name: str, where: str) -> Any:
    module, _, qualname = name.partition(":")
    if not (module == "hp115id" or module.startswith("hp115id.")):
        raise InputFileError(f"{where}: refuses to rebuild {name!r} (not a class of hp115id)")
    try:
        obj: Any = importlib.import_module(module)
        for part in qualname.split("."):
            obj = getattr(obj, part)
    except (ImportError, AttributeError):
        raise InputFileError(f"{where}: no class {name!r} in this version of hp115id") \
            from None
    return obj


def _decode_dataclass(data: dict[str, Any], where: str) -> Any:
    cls = _class(data["__dataclass__"], where)
    values = {k: decode(v, where) for k, v in data["fields"].items()}
    init = {f.name for f in dataclasses.fields(cls) if f.init}
    obj = cls(**{k: v for k, v in values.items() if k in init})
    for key, value in values.items():
        if key not in init:
            object.__setattr__(obj, key, value)
    return obj


def same_state(a: Any, b: Any) -> bool:
    """Whether two objects have the same stored state, every mapping in the same order (what a
    round trip must keep)."""
    return bool(json.dumps(encode(a)) == json.dumps(encode(b)))


def figure_of(ax: Any) -> Any:
    """The :class:`~matplotlib.figure.Figure` of an Axes (what ``plot()`` returns)."""
    return ax.figure
