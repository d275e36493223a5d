"""Equation error: ordinary least squares of force and moment coefficients on named regressors
(statsmodels), with conventional and coloured-residual-corrected standard errors.

The regressors are record channels (SI, radians), powers and products of them (``beta^3``,
``beta*da``) or ``1`` for the bias; each model maps parameter names to regressors, e.g.
``Cl = Cl_beta beta + Cl_p phat + ... + Cl_0``. Which candidates belong in a model can be
chosen from the data (:mod:`hp115id.estimation.structure`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from hp115id.errors import ParameterError
from hp115id.estimation.colored import colored_covariance
from hp115id.estimation.result import EstimationResult


def regressor_column(record: pd.DataFrame, regressor: str, name: str,
                     method: str = "equation error") -> np.ndarray:
    """A regressor: ``1``, a channel, a power ``beta^3`` or a product ``beta*da`` of them
    (``method`` names the estimator in an error)."""
    if regressor.strip() == "1":
        return np.ones(len(record))
    column = np.ones(len(record))
    for factor in regressor.split("*"):
        channel, _, power = factor.strip().partition("^")
        if channel not in record:
            raise ParameterError(f"{method}: regressor {regressor!r} of {name} needs "
                                 f"channel {channel!r}, not in the record (channels: "
                                 f"{list(record.columns)})")
        if power and not power.isdigit():
            raise ParameterError(f"{method}: regressor {regressor!r} of {name}: the "
                                 "power must be a whole number (beta^3)")
        column = column * record[channel].to_numpy(dtype=float) ** (int(power) if power else 1)
    return column


@dataclass
class EquationError:
    """OLS of outputs on regressors.

    Parameters
    ----------
    models : mapping
        Output channel -> ordered mapping of parameter name -> regressor channel (or ``"1"``).
    """

    models: Mapping[str, Mapping[str, str]]
    params_: dict[str, float] = field(default_factory=dict, init=False)
    stderr_: dict[str, float] = field(default_factory=dict, init=False)
    stderr_corrected_: dict[str, float] = field(default_factory=dict, init=False)
    fit_: dict[str, dict[str, float]] = field(default_factory=dict, init=False)
    cov_: pd.DataFrame = field(default_factory=pd.DataFrame, init=False)
    cov_corrected_: pd.DataFrame = field(default_factory=pd.DataFrame, init=False)

    def fit(self, record: pd.DataFrame) -> EquationError:
        """Estimate every model on one record (a frame of channels); returns ``self``."""
        from statsmodels.regression.linear_model import OLS

        blocks, corrected_blocks = [], []
        for output, terms in self.models.items():
            X, names = self._regressors(record, terms)
            if output not in record:
                raise ParameterError(f"equation error: output {output!r} is not in the record "
                                     f"(channels: {list(record.columns)})")
            y = record[output].to_numpy(dtype=float)
            if np.linalg.matrix_rank(X) < X.shape[1]:
                raise ParameterError(f"equation error for {output}: regressors {names} are "
                                     "linearly dependent (no excitation or a duplicated "
                                     "regressor): unidentifiable")
            result = OLS(y, X).fit()
            residuals = np.asarray(result.resid, dtype=float)
            corrected_cov = colored_covariance(X, residuals)
            corrected = np.sqrt(np.diag(corrected_cov))
            for i, name in enumerate(names):
                self.params_[name] = float(result.params[i])
                self.stderr_[name] = float(result.bse[i])
                self.stderr_corrected_[name] = float(corrected[i])
            self.fit_[output] = {"rms": float(np.sqrt(np.mean(residuals**2))),
                                 "r2": float(result.rsquared)}
            blocks.append(pd.DataFrame(np.asarray(result.cov_params()), index=names,
                                       columns=names))
            corrected_blocks.append(pd.DataFrame(corrected_cov, index=names, columns=names))
        self.cov_ = pd.concat(blocks).reindex(columns=list(self.params_)).fillna(0.0)
        self.cov_corrected_ = pd.concat(corrected_blocks).reindex(
            columns=list(self.params_)).fillna(0.0)
        return self

    @staticmethod
    def _regressors(record: pd.DataFrame, terms: Mapping[str, str]
                    ) -> tuple[np.ndarray, list[str]]:
        columns = [regressor_column(record, regressor, name)
                   for name, regressor in terms.items()]
        return np.column_stack(columns), list(terms)

    def result(self) -> EstimationResult:
        """The fitted values as an :class:`EstimationResult`."""
        parameters = {n: {"value": self.params_[n], "se": self.stderr_[n],
                          "se_corrected": self.stderr_corrected_[n]} for n in self.params_}
        return EstimationResult("ee", parameters, self.fit_, self.cov_)
