"""The result every estimation method returns."""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from hp115id.results import FORMAT_KEY, Result, figure_of


@dataclass(frozen=True, repr=False)
class EstimationResult(Result):
    """Parameter estimates with their uncertainty and the fit to each output.

    Attributes
    ----------
    method : str
        ``ee``, ``oe``, ``ekf``, ``fem``, ``timevector``, ``ftr``, ``fdoe``, ``rls``,
        ``rftr`` or ``ukf`` (see :data:`METHODS`).
    estimates : dict
        Name -> ``{"value", "se", "se_corrected"}`` (se: conventional; se_corrected: for
        coloured residuals, Morelli's method). :attr:`parameters` is the same as a table.
    fit : dict
        Output -> ``{"rms", "r2"}``.
    covariance : pandas.DataFrame
        Parameter covariance (conventional), indexed by name.
    converged : bool
        Whether the iterations met their stopping rule.
    iterations : int
        Iterations taken.
    extra : dict
        Method-specific detail (record, noise sd, time histories, parameter histories).
    """

    method: str
    estimates: dict[str, dict[str, float]]
    fit: dict[str, dict[str, float]]
    covariance: pd.DataFrame
    converged: bool = True
    iterations: int = 1
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def parameters(self) -> pd.DataFrame:
        """The estimates as a table: columns ``value, se, se_corrected``, indexed by name."""
        frame = pd.DataFrame.from_dict(self.estimates, orient="index")
        frame.index.name = "parameter"
        return frame.reindex(columns=["value", "se", "se_corrected"])

    def to_dict(self) -> dict[str, Any]:
        """The CLI's JSON form (keys are a contract)."""
        return {"method": self.method, "converged": self.converged,
                "iterations": self.iterations, "parameters": self.estimates, "fit": self.fit}

    def file_dict(self) -> dict[str, Any]:
        """What ``hp115id estimate --out`` writes: the contract keys, the covariance and the
        method's extra detail."""
        return {**self.to_dict(), "covariance": self.covariance.to_dict(), "extra": self.extra}

    @classmethod
    def read(cls, path: str | Path) -> EstimationResult:
        """A result written by :meth:`to_json` or ``hp115id estimate --out`` (also one written
        before the exact state was stored)."""
        from hp115id.errors import InputFileError

        try:
            data = json.loads(Path(path).read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise InputFileError(f"{path}: not found (run the estimate first)") from None
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise InputFileError(f"{path}: not an hp115id estimate result ({exc})") from None
        if isinstance(data, dict) and FORMAT_KEY in data:
            return cls.from_json_object(data, str(path))
        try:
            cov = pd.DataFrame(data.get("covariance", {}))
            return cls(data["method"], data["parameters"], data.get("fit", {}), cov,
                       bool(data.get("converged", True)), int(data.get("iterations", 1)),
                       data.get("extra", {}))
        except (KeyError, TypeError, AttributeError) as exc:
            raise InputFileError(f"{path}: not an hp115id estimate result ({exc})") from None

    def to_frame(self) -> pd.DataFrame:
        """One row per parameter (:attr:`parameters`)."""
        return self.parameters

    def correlation(self) -> pd.DataFrame:
        """Parameter correlation matrix."""
        sd = np.sqrt(np.diag(self.covariance.to_numpy()))
        corr = self.covariance.to_numpy() / np.outer(sd, sd)
        return pd.DataFrame(corr, index=self.covariance.index, columns=self.covariance.columns)

    def plot(self, ax: Any = None) -> Any:
        """Each estimate with its 2-sigma bar (corrected se), relative to its value; the
        measured and fitted outputs instead when the result holds time histories."""
        import matplotlib.pyplot as plt

        frame = self.parameters
        if ax is None:
            _, ax = plt.subplots(figsize=(6.5, 0.35 * len(frame) + 1.5))
        y = np.arange(len(frame))
        scale = np.where(frame["value"].abs() > 0, frame["value"].abs(), 1.0)
        ax.errorbar(frame["value"] / scale, y, xerr=2 * frame["se_corrected"] / scale, fmt="o",
                    capsize=3, label="estimate +- 2 se (corrected)")
        ax.set_yticks(y, list(frame.index))
        ax.axvline(0.0, color="k", lw=0.6)
        ax.set_xlabel("estimate / |estimate| [-]")
        ax.set_title(f"{self.method}: estimates and their 2-sigma bars")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="lower right")
        return figure_of(ax)

    def __repr__(self) -> str:
        shown = ", ".join(f"{k}={v['value']:.4g}+-{v['se_corrected']:.2g}"
                          for k, v in list(self.estimates.items())[:6])
        more = f", ... ({len(self.estimates)} parameters)" if len(self.estimates) > 6 else ""
        state = "" if self.converged else ", NOT converged"
        return f"EstimationResult({self.method}: {shown}{more}{state})"


def fit_statistics(outputs: Sequence[str], residuals: Sequence[np.ndarray],
                   measured: Sequence[np.ndarray] | None) -> dict[str, dict[str, float]]:
    """RMS residual and coefficient of determination of each output over all records
    (``residuals`` and ``measured``: one (n_out, N) array per record)."""
    v = np.concatenate(residuals, axis=1)
    out = {}
    for i, o in enumerate(outputs):
        r2 = math.nan
        if measured is not None:
            z = np.concatenate([m[i] for m in measured])
            r2 = float(1.0 - np.sum(v[i] ** 2) / np.sum((z - z.mean()) ** 2))
        out[o] = {"rms": float(np.sqrt(np.mean(v[i] ** 2))), "r2": r2}
    return out
