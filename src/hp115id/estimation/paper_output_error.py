"""Output error on the paper's lateral model at one flight condition (the HP 115 records).

The model is Eqs. (1a)-(1e) at the record's trim alpha written as a state-space spec
(:func:`hp115id.estimation.hp115_model.hp115_spec`), fitted by
:class:`~hp115id.estimation.output_error.StateSpaceOutputError`. Parameters are addressed
by the paper's names (``y1, y3, l1, l3, n1, n3, n5, yp, yr, lp, lr, np, nr`` and controls
``y_da, l_da, n_dr, ...``), initial states (``beta0, p0, r0, phi0, psi0``; a measured one
starts at its first sample) and output biases (``bias_beta, bias_p, ...``). Free parameters
are estimated; every other one keeps its model value.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from hp115id.aircraft import FlightCondition
from hp115id.errors import ParameterError
from hp115id.estimation.hp115_model import hp115_spec
from hp115id.estimation.output_error import StateSpaceOutputError
from hp115id.estimation.result import EstimationResult

FloatArray = NDArray[np.float64]
OUTPUTS = ("beta", "p", "r", "phi", "ay")


@dataclass
class PaperOutputError:
    """Output-error estimator on one record of the paper's model.

    Parameters
    ----------
    condition : FlightCondition
        The model at the record's trim alpha (start values of every parameter).
    free : sequence of str
        Names of the estimated parameters.
    bounds : mapping, optional
        Name -> (low, high).
    start : mapping, optional
        Start values overriding the model's (e.g. from equation error).
    max_iter : int
        Gauss-Newton iterations at most.
    outputs : sequence of str
        Which of ``beta, p, r, phi, ay`` are fitted.
    hold : {"linear", "zoh"}
        How controls vary between samples.
    noise_rule : {"full", "sidpac"}
        How the noise covariance is re-estimated (:mod:`hp115id.estimation.ml`).
    progress : bool
        Show a tqdm bar of Gauss-Newton iterations.
    kernel : {"compiled", "reference"}
        The model's simulations by the numba loop or numpy (see
        :meth:`~hp115id.estimation.state_space.StateSpaceModel.simulate`).
    """

    condition: FlightCondition
    free: Sequence[str]
    bounds: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    start: Mapping[str, float] = field(default_factory=dict)
    max_iter: int = 40
    outputs: Sequence[str] = OUTPUTS
    hold: str = "linear"
    noise_rule: str = "full"
    progress: bool = False
    kernel: str = "compiled"
    params_: dict[str, float] = field(default_factory=dict, init=False)
    stderr_: dict[str, float] = field(default_factory=dict, init=False)
    stderr_corrected_: dict[str, float] = field(default_factory=dict, init=False)
    cov_: pd.DataFrame = field(default_factory=pd.DataFrame, init=False)
    noise_cov_: FloatArray = field(default_factory=lambda: np.zeros(0), init=False)
    iterations_: int = field(default=0, init=False)
    converged_: bool = field(default=False, init=False)
    simulations_: int = field(default=0, init=False)
    residuals_: FloatArray = field(default_factory=lambda: np.zeros(0), init=False)
    estimator_: StateSpaceOutputError | None = field(default=None, init=False)

    def fit(self, record: pd.DataFrame) -> PaperOutputError:
        """Estimate the free parameters from a record (channels time, beta, p, r, phi, ay, da,
        dr in SI); returns ``self``."""
        if not self.free:
            raise ParameterError("output error needs at least one free parameter")
        unknown = [o for o in self.outputs if o not in OUTPUTS]
        if unknown:
            raise ParameterError(f"output error: outputs {unknown} are not of the model "
                                 f"{list(OUTPUTS)}")
        spec = hp115_spec(self.condition)
        spec = spec.model_copy(update={"outputs": {o: spec.outputs[o] for o in self.outputs}})
        frame = record.copy()
        for channel in ("da", "dr"):
            if channel not in frame:
                frame[channel] = 0.0
        est = StateSpaceOutputError(spec, list(self.free), (), self.start, self.bounds,
                                    self.noise_rule, self.hold, self.max_iter,
                                    self.progress, self.kernel).fit(frame)
        assert est.fit_ is not None
        self.estimator_ = est
        self.params_, self.stderr_ = est.params_, est.stderr_
        self.stderr_corrected_, self.cov_ = est.stderr_corrected_, est.cov_
        self.noise_cov_ = np.diag(est.fit_.noise_cov)
        self.residuals_ = est.fit_.residuals[0]
        self.iterations_, self.converged_ = est.fit_.iterations, est.fit_.converged
        self.simulations_ = est.fit_.simulations
        return self

    def result(self) -> EstimationResult:
        """As an :class:`EstimationResult` (se: Cramer-Rao bound; se_corrected: corrected
        for coloured residuals)."""
        if self.estimator_ is None:
            raise ParameterError("output error: fit before asking for the result")
        return self.estimator_.result()
