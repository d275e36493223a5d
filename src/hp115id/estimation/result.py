"""The result every estimation method returns."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd


@dataclass(frozen=True)
class EstimationResult:
    """Parameter estimates with their uncertainty and the fit to each output.

    Attributes
    ----------
    method : str
        ``ee``, ``oe``, ``ekf`` or ``timevector``.
    parameters : dict
        Name -> ``{"value", "se", "se_corrected"}`` (se: conventional; se_corrected: for
        coloured residuals, Morelli's method).
    fit : dict
        Output -> ``{"rms", "r2"}``.
    covariance : pandas.DataFrame
        Parameter covariance (conventional), indexed by name.
    """

    method: str
    parameters: dict[str, dict[str, float]]
    fit: dict[str, dict[str, float]]
    covariance: pd.DataFrame
    converged: bool = True
    iterations: int = 1
    extra: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """The CLI's JSON form (keys are a contract)."""
        return {"method": self.method, "converged": self.converged,
                "iterations": self.iterations, "parameters": self.parameters, "fit": self.fit}

    @classmethod
    def read(cls, path: str | Path) -> EstimationResult:
        """A result written by ``hp115id estimate`` (the full JSON)."""
        import json

        from hp115id.errors import InputFileError

        try:
            data = json.loads(Path(path).read_text(encoding="utf-8"))
            cov = pd.DataFrame(data.get("covariance", {}))
            return cls(data["method"], data["parameters"], data.get("fit", {}), cov,
                       bool(data.get("converged", True)), int(data.get("iterations", 1)),
                       data.get("extra", {}))
        except FileNotFoundError:
            raise InputFileError(f"{path}: not found (run the estimate first)") from None
        except (json.JSONDecodeError, KeyError, TypeError) as exc:
            raise InputFileError(f"{path}: not an hp115id estimate result ({exc})") from None

    def to_frame(self) -> pd.DataFrame:
        """One row per parameter."""
        return pd.DataFrame.from_dict(self.parameters, orient="index")

    def correlation(self) -> pd.DataFrame:
        """Parameter correlation matrix."""
        sd = np.sqrt(np.diag(self.covariance.to_numpy()))
        corr = self.covariance.to_numpy() / np.outer(sd, sd)
        return pd.DataFrame(corr, index=self.covariance.index, columns=self.covariance.columns)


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
