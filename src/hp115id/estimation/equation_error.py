"""Equation error: ordinary least squares of force and moment coefficients on named regressors
(statsmodels), with conventional and coloured-residual-corrected standard errors.

The regressors are record channels (SI, radians) or ``1`` for the bias; each model maps
parameter names to regressors, e.g. ``Cl = Cl_beta beta + Cl_p phat + ... + Cl_0``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from hp115id.errors import ParameterError
from hp115id.estimation.colored import colored_covariance
from hp115id.estimation.result import EstimationResult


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

    def fit(self, record: pd.DataFrame) -> EquationError:
        """Estimate every model on one record (a frame of channels); returns ``self``."""
        import statsmodels.api as sm

        blocks = []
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
            result = sm.OLS(y, X).fit()
            residuals = np.asarray(result.resid, dtype=float)
            corrected = np.sqrt(np.diag(colored_covariance(X, residuals)))
            for i, name in enumerate(names):
                self.params_[name] = float(result.params[i])
                self.stderr_[name] = float(result.bse[i])
                self.stderr_corrected_[name] = float(corrected[i])
            self.fit_[output] = {"rms": float(np.sqrt(np.mean(residuals**2))),
                                 "r2": float(result.rsquared)}
            blocks.append(pd.DataFrame(np.asarray(result.cov_params()), index=names,
                                       columns=names))
        self.cov_ = pd.concat(blocks).fillna(0.0).reindex(columns=list(self.params_))
        self.cov_ = self.cov_.fillna(0.0)
        return self

    @staticmethod
    def _regressors(record: pd.DataFrame, terms: Mapping[str, str]
                    ) -> tuple[np.ndarray, list[str]]:
        columns: list[np.ndarray] = []
        names: Sequence[str] = list(terms)
        for name, regressor in terms.items():
            if regressor == "1":
                columns.append(np.ones(len(record)))
            elif regressor in record:
                columns.append(record[regressor].to_numpy(dtype=float))
            else:
                raise ParameterError(f"equation error: regressor {regressor!r} of {name} is not "
                                     f"in the record (channels: {list(record.columns)})")
        return np.column_stack(columns), list(names)

    def result(self) -> EstimationResult:
        """The fitted values as an :class:`EstimationResult`."""
        parameters = {n: {"value": self.params_[n], "se": self.stderr_[n],
                          "se_corrected": self.stderr_corrected_[n]} for n in self.params_}
        return EstimationResult("ee", parameters, self.fit_, self.cov_)
