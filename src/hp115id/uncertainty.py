"""How sure a predicted limit cycle is: the estimated derivatives' uncertainty carried to
sigma_s, omega_s, the divergence angle and the probability that a cycle exists.

Parameters and their joint covariance come from estimation results (``hp115id estimate``'s
JSON: values, covariance, conventional and corrected standard errors) and from the
odd-polynomial fits (``fit-static``'s JSON: coefficients with their bootstrap covariance), one
block per source, correlations within a source kept.

Convention: the uncertainty is *relative*. An estimate ``v +- C`` at its record's alpha
gives the relative covariance ``C_ij / (v_i v_j)``; a draw ``eps ~ N(0, Sigma_rel)`` scales
the model's derivative by ``1 + eps`` at every alpha (:meth:`Aircraft.scaled`), so a 2 %
uncertainty of n3 at 21 deg is a 2 % uncertainty of n3 over the whole alpha range.
With ``use = "corrected"`` (default) the covariance is rescaled to the standard errors
corrected for coloured residuals (correlations unchanged).

Monte Carlo: each draw is one task with its own spawned seed (:mod:`hp115id.parallel`), through
the averaging predictor (vectorised over alpha: thousands of draws) or exact periodic orbits
at a few alphas (fewer draws, the check). The delta method linearises the same predictors
(central differences in ``eps``) and gives ``sd = sqrt(J Sigma_rel J^T)``; the summary flags
the alphas where the two disagree by more than 25 % or a cycle does not always exist (near the
onset the amplitude goes as ``sqrt(alpha - alpha_div)``: the linearisation fails there).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from hp115id.aircraft import Aircraft, FlightCondition, scaled_copies
from hp115id.dynamics import LateralDynamics
from hp115id.errors import InputFileError, ParameterError
from hp115id.io import atomic_write, sha256_of
from hp115id.limitcycle.batch import average_many
from hp115id.modes_over_alpha import divergence_alpha_fast, divergence_alpha_many
from hp115id.parallel import MapResult, rng_from, run_tasks, spawn_seeds, with_batch
from hp115id.results import Result, figure_of

FloatArray = NDArray[np.float64]
DISAGREE = 0.25


# ---------------------------------------------------------------- the parameter distribution
@dataclass(frozen=True)
class RelativeCovariance:
    """Names and the relative covariance of their draws (block diagonal over sources)."""

    names: tuple[str, ...]
    cov: FloatArray
    sources: tuple[str, ...] = ()

    @property
    def relative_sd(self) -> dict[str, float]:
        return dict(zip(self.names, np.sqrt(np.diag(self.cov)).tolist(), strict=True))

    def cholesky(self) -> FloatArray:
        """A square root (eigenvalues floored at 0: a bootstrap covariance may be singular)."""
        values, vectors = np.linalg.eigh(0.5 * (self.cov + self.cov.T))
        return np.asarray(vectors * np.sqrt(np.clip(values, 0.0, None)))

    @classmethod
    def combine(cls, blocks: Sequence[tuple[list[str], FloatArray, str]]) -> RelativeCovariance:
        names: list[str] = []
        for block_names, _, where in blocks:
            clash = sorted(set(names) & set(block_names))
            if clash:
                raise ParameterError(f"{where}: {clash} already come from another source")
            names.extend(block_names)
        cov = np.zeros((len(names), len(names)))
        k = 0
        for block_names, block, _ in blocks:
            n = len(block_names)
            cov[k:k + n, k:k + n] = block
            k += n
        return cls(tuple(names), cov, tuple(w for *_, w in blocks))


def _relative(values: FloatArray, cov: FloatArray, names: list[str], where: str) -> FloatArray:
    small = [n for n, v in zip(names, values, strict=True) if abs(v) < 1e-12]
    if small:
        raise ParameterError(f"{where}: {small} are zero: a relative uncertainty needs a "
                             "non-zero estimate")
    return np.asarray(cov / np.outer(values, values))


def from_estimate(path: Path, names: Sequence[str], use: str = "corrected"
                  ) -> tuple[list[str], FloatArray, str]:
    """A block from an ``estimate`` result JSON."""
    data = _read_json(path)
    params = data.get("parameters", {})
    missing = [n for n in names if n not in params]
    if missing:
        raise ParameterError(f"{path}: no estimate of {missing} (it has {sorted(params)})")
    cov_table = data.get("covariance", {})
    names = list(names)
    try:
        cov = np.array([[float(cov_table[b][a]) for b in names] for a in names])
    except KeyError:
        cov = np.diag([float(params[n]["se"]) ** 2 for n in names])
    if use == "corrected":
        scale = np.array([params[n]["se_corrected"] / params[n]["se"] for n in names])
        cov = cov * np.outer(scale, scale)
    values = np.array([float(params[n]["value"]) for n in names])
    return names, _relative(values, cov, names, str(path)), str(path)


def from_fit(path: Path, names: Sequence[str], alpha_deg: float
             ) -> tuple[list[str], FloatArray, str]:
    """A block from a ``fit-static`` JSON: the fit at the alpha nearest ``alpha_deg``."""
    data = _read_json(path)
    fits = data.get("fits", [])
    if not fits:
        raise InputFileError(f"{path}: no fits in this file")
    fit = min(fits, key=lambda f: abs(float(f["alpha_deg"]) - alpha_deg))
    coef = fit["coefficients"]
    missing = [n for n in names if n not in coef]
    if missing:
        raise ParameterError(f"{path}: the fit at {fit['alpha_deg']:.1f} deg has no {missing}")
    names = list(names)
    table = fit.get("covariance") or {}
    if table:
        cov = np.array([[float(table[a][b]) for b in names] for a in names])
    else:
        cov = np.diag([float(fit["stderr"][n]) ** 2 for n in names])
    values = np.array([float(coef[n]) for n in names])
    where = f"{path} (alpha {fit['alpha_deg']:.1f} deg)"
    return names, _relative(values, cov, names, where), where


def _read_json(path: Path) -> dict[str, Any]:
    try:
        return dict(json.loads(Path(path).read_text(encoding="utf-8")))
    except FileNotFoundError:
        raise InputFileError(f"{path}: not found (run the stage that writes it first, e.g. "
                             "make all or hp115id estimate ... --out)") from None
    except json.JSONDecodeError as exc:
        raise InputFileError(f"{path}, line {exc.lineno}: not JSON ({exc.msg})") from None


# ---------------------------------------------------------------- one draw (a task)
def cached_aircraft(path: str, sha256: str | None = None) -> Aircraft:
    """The aircraft file, read once per process and contents (every draw of a task chunk
    scales it); ``sha256`` (of the file, as the task recorded it) keys the cache, so a file
    changed under the same name is read again."""
    return _aircraft_of(path, sha256 or sha256_of(path))


@lru_cache(maxsize=8)
def _aircraft_of(path: str, sha256: str) -> Aircraft:
    aircraft = Aircraft.from_toml(path)
    if sha256_of(path) != sha256:
        raise ParameterError(f"{path}: changed while the study ran (its sha256 is not the one "
                             "the study started with); run it again")
    return aircraft


def predict_cycles(aircraft: Aircraft, variant: str, alphas_deg: Sequence[float],
                   method: str) -> dict[str, list[Any]]:
    """Stable-cycle sigma_s (rad), omega_s (rad/s) and existence at each alpha."""
    return predict_cycles_many(aircraft, variant, alphas_deg, method, {})[0]


def predict_cycles_many(aircraft: Aircraft, variant: str, alphas_deg: Sequence[float],
                        method: str, factors: Mapping[str, FloatArray]
                        ) -> list[dict[str, list[Any]]]:
    """:func:`predict_cycles` of every copy of ``aircraft`` scaled by ``factors`` (name ->
    (D,), as :meth:`Aircraft.at_many_scaled`; none: the aircraft itself), the averaging of
    all of them in one batch."""
    copies = scaled_copies(factors)
    alphas = np.radians(np.asarray(alphas_deg, dtype=float))
    condition = aircraft.at_many_scaled(np.tile(alphas, (copies, 1)), factors, variant)
    quartics = np.moveaxis(LateralDynamics.from_condition(condition).quartic(), -1, 0)
    batch = average_many(quartics, np.tile(alphas, copies))
    sigmas = batch.sigma_s.reshape(copies, -1)
    omegas = batch.omega_s.reshape(copies, -1)
    stables = batch.stable.reshape(copies, -1)
    if method == "approx":
        found = np.isfinite(sigmas) & stables
        return [{"sigma_s_rad": np.where(ok, sigma, np.nan).tolist(),
                 "omega_s": np.where(ok, omega, np.nan).tolist(), "exists": ok.tolist()}
                for sigma, omega, ok in zip(sigmas, omegas, found, strict=True)]
    return _exact_cycles(aircraft, variant, alphas, condition, factors, sigmas, omegas,
                         stables)


def _exact_cycles(aircraft: Aircraft, variant: str, alphas: FloatArray,
                  condition: FlightCondition, factors: Mapping[str, FloatArray],
                  sigmas: FloatArray, omegas: FloatArray, stables: NDArray[np.bool_]
                  ) -> list[dict[str, list[Any]]]:
    """The stable exact orbit of every copy at each alpha. The vectorised averaging's
    smallest cycle is the start; when it is stable and shooting from it finds a stable
    orbit, that is the stable cycle predict_exact would return (cycles come by increasing
    amplitude): those first attempts run as one batch (:func:`first_orbits`). Otherwise the
    copy's own condition is tried as :func:`exact_orbit` does (relaxing the start), then
    every averaging cycle (:func:`predict_exact`)."""
    from hp115id.limitcycle.lateral import first_orbits

    copies, count = sigmas.shape
    guessed = np.isfinite(sigmas) & stables
    orbits = first_orbits(LateralDynamics.from_condition(condition),
                          np.where(guessed, sigmas, np.nan).ravel(),
                          np.where(guessed, omegas, np.nan).ravel())
    out: list[dict[str, list[Any]]] = []
    for d in range(copies):
        copy: Aircraft | None = None
        sigma: list[float] = []
        omega: list[float] = []
        exists: list[bool] = []
        for i, alpha in enumerate(alphas):
            orbit = orbits[d * count + i]
            found: tuple[float, float] | None
            if orbit is not None and orbit.stable:
                found = (abs(orbit.harmonic(0)), orbit.omega)
            else:
                if copy is None:
                    copy = aircraft.scaled({k: float(v[d]) for k, v in factors.items()})
                found = _stable_cycle(copy, variant, float(alpha), float(sigmas[d, i]),
                                      float(omegas[d, i]), bool(guessed[d, i]) and orbit is None)
            exists.append(found is not None)
            sigma.append(found[0] if found else math.nan)
            omega.append(found[1] if found else math.nan)
        out.append({"sigma_s_rad": sigma, "omega_s": omega, "exists": exists})
    return out


def _stable_cycle(aircraft: Aircraft, variant: str, alpha_rad: float, sigma_guess: float,
                  omega_guess: float, relax: bool) -> tuple[float, float] | None:
    """``(sigma_s, omega_s)`` of the stable exact orbit at one condition: from the averaging
    guess with its start relaxed onto the orbit when ``relax`` (the batch's first attempt
    failed), else (or if that is not stable) from every averaging cycle."""
    from hp115id.limitcycle.exact import ShootingError
    from hp115id.limitcycle.lateral import exact_orbit, predict_exact

    dyn = LateralDynamics.from_condition(aircraft.at(alpha_rad, variant))
    if relax:
        try:
            cycle = exact_orbit(dyn, sigma_guess, omega_guess, stable_guess=True)
            if cycle.stable:
                return cycle.sigma_s_rad, cycle.omega_s
        except ShootingError:
            pass
    stable = predict_exact(dyn).stable
    return None if stable is None else (stable.sigma_s_rad, stable.omega_s)


def limit_cycle_draws(tasks: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """:func:`limit_cycle_draw` of tasks of one study (the same aircraft, variant, alphas,
    method and names; otherwise one by one), their averaging, eigenvalues and first
    shooting attempts batched: 0.5-1 ms a draw against 2-4 ms one by one (the cost was
    Python's around small numpy calls; ``benchmarks/bench_parallel.py``)."""
    first = tasks[0]
    shared = ("aircraft", "aircraft_sha256", "variant", "alphas_deg", "method", "names")
    if any(task.get(key) != first.get(key) for task in tasks[1:] for key in shared):
        return [limit_cycle_draws([task])[0] for task in tasks]
    names = first["names"]
    eps = np.array([np.zeros(len(names)) if task.get("nominal") else
                    np.asarray(task["sqrt_cov"], dtype=float)
                    @ rng_from(task["seed"]).standard_normal(len(task["sqrt_cov"][0]))
                    for task in tasks]).reshape(len(tasks), len(names))
    factors = {name: 1 + eps[:, j] for j, name in enumerate(names)}
    aircraft = cached_aircraft(first["aircraft"], first.get("aircraft_sha256"))
    cycles = predict_cycles_many(aircraft, first["variant"], first["alphas_deg"],
                                 first["method"], factors)
    divergence = divergence_alpha_many(aircraft, first["variant"], factors)
    return [{**cycle, "divergence_alpha_deg": math.degrees(div) if np.isfinite(div)
             else math.nan, "eps": row.tolist()}
            for cycle, div, row in zip(cycles, divergence, eps, strict=True)]


@with_batch(limit_cycle_draws)
def limit_cycle_draw(task: dict[str, Any]) -> dict[str, Any]:
    """One Monte Carlo draw: relative factors from the task's own seed, then the cycles
    (``sigma_s_rad``, ``omega_s``, ``exists`` per alpha, ``divergence_alpha_deg``, ``eps``).
    :func:`limit_cycle_draws` of the one task, so a draw is the same number whatever chunk
    it is computed in."""
    return limit_cycle_draws([task])[0]


# ---------------------------------------------------------------- the study
@dataclass
class UncertaintyStudy:
    """Monte Carlo and delta-method propagation for one aircraft and variant.

    Parameters
    ----------
    aircraft_path : Path
        The nominal model.
    variant : str
        Model variant.
    distribution : RelativeCovariance
        What is uncertain, and how much.
    alphas_deg : sequence of float
        Where sigma_s is predicted.
    method : {"approx", "exact"}
        Averaging or exact periodic orbits.
    seed : int
        Root of the spawned per-draw seeds.
    """

    aircraft_path: Path
    variant: str
    distribution: RelativeCovariance
    alphas_deg: Sequence[float]
    method: str = "approx"
    seed: int = 0
    result_: MapResult | None = field(default=None, init=False)
    delta_: dict[str, FloatArray] | None = field(default=None, init=False)

    def tasks(self, draws: int) -> list[dict[str, Any]]:
        """Task 0 is the nominal model; tasks 1..draws are the draws."""
        if self.method not in ("approx", "exact"):
            raise ParameterError(f"--method must be approx or exact, not {self.method!r}")
        if draws < 2:
            raise ParameterError(f"--draws must be at least 2, got {draws}")
        base = {"aircraft": str(self.aircraft_path),
                "aircraft_sha256": sha256_of(self.aircraft_path), "variant": self.variant,
                "alphas_deg": [float(a) for a in self.alphas_deg], "method": self.method,
                "names": list(self.distribution.names),
                "sqrt_cov": self.distribution.cholesky().tolist()}
        seeds = spawn_seeds(self.seed, draws)
        return [{**base, "nominal": True, "seed": [self.seed]},
                *({**base, "seed": s} for s in seeds)]

    def matches(self, store: Path, draws: int) -> bool:
        """Whether ``store`` holds draws of this very study (same settings and seed)."""
        from hp115id.parallel import fingerprint

        try:
            header = json.loads(store.read_text(encoding="utf-8").splitlines()[0])
        except (OSError, IndexError, json.JSONDecodeError):
            return False
        return bool(header.get("fingerprint") == fingerprint(
            f"uncertainty-{self.method}", self.tasks(draws)))

    def run(self, draws: int, backend: Any = None, store: Path | None = None,
            progress: bool = False, chunk_size: int | None = None) -> UncertaintyStudy:
        """Run the draws (resuming from ``store`` if it holds some); returns ``self``."""
        tasks = self.tasks(draws)
        size = chunk_size or (50 if self.method == "approx" else 20)
        self.result_ = run_tasks(limit_cycle_draw, tasks, backend, size, store, progress,
                                 desc=f"uncertainty ({self.method})",
                                 name=f"uncertainty-{self.method}")
        return self

    # ------------------------------------------------------------ delta method
    def delta_method(self, step: float = 1e-4) -> dict[str, FloatArray]:
        """Linearised sd of sigma_s, omega_s (per alpha) and the divergence angle (computed
        once, then kept in ``delta_``)."""
        if self.delta_ is None:
            self.delta_ = self._delta(step)
        return self.delta_

    def _delta(self, step: float) -> dict[str, FloatArray]:
        names = list(self.distribution.names)
        base = cached_aircraft(str(self.aircraft_path), sha256_of(self.aircraft_path))

        def evaluate(eps: FloatArray) -> tuple[FloatArray, FloatArray, float]:
            ac = base.scaled(dict(zip(names, (1 + eps).tolist(), strict=True)))
            out = predict_cycles(ac, self.variant, self.alphas_deg, self.method)
            div = divergence_alpha_fast(ac, self.variant)
            return (np.asarray(out["sigma_s_rad"]), np.asarray(out["omega_s"]),
                    math.nan if div is None else math.degrees(div))

        k = len(names)
        J_sigma = np.zeros((len(self.alphas_deg), k))
        J_omega = np.zeros_like(J_sigma)
        J_div = np.zeros(k)
        for i in range(k):
            e = np.zeros(k)
            e[i] = step
            sp, op, dp = evaluate(e)
            sm, om, dm = evaluate(-e)
            J_sigma[:, i] = (sp - sm) / (2 * step)
            J_omega[:, i] = (op - om) / (2 * step)
            J_div[i] = (dp - dm) / (2 * step)
        C = self.distribution.cov
        return {"sigma_s_rad": np.sqrt(np.einsum("ai,ij,aj->a", J_sigma, C, J_sigma)),
                "omega_s": np.sqrt(np.einsum("ai,ij,aj->a", J_omega, C, J_omega)),
                "divergence_alpha_deg": np.array(math.sqrt(J_div @ C @ J_div))}

    # ------------------------------------------------------------ summary
    def summary(self) -> pd.DataFrame:
        """One row per alpha: nominal, Monte Carlo mean/sd/95 % interval, existence
        probability, delta-method sd and band, and whether the two disagree."""
        if self.result_ is None:
            raise ParameterError("run the study before summarising it")
        results = self.result_.results
        nominal = results[0]
        if nominal is None:
            raise ParameterError("the nominal model failed: "
                                 f"{self.result_.failures[0].error}")
        draws = [r for r in results[1:] if r is not None]
        sigma = np.array([r["sigma_s_rad"] for r in draws], dtype=float)
        omega = np.array([r["omega_s"] for r in draws], dtype=float)
        exists = np.array([r["exists"] for r in draws], dtype=bool)
        delta = self.delta_method()
        rows = []
        for j, alpha in enumerate(self.alphas_deg):
            s = sigma[exists[:, j], j]
            o = omega[exists[:, j], j]
            nominal_sigma = float(nominal["sigma_s_rad"][j])
            row = {"alpha_deg": float(alpha), "sigma_s_nominal_rad": nominal_sigma,
                   "p_exists": float(exists[:, j].mean()), "draws": len(draws)}
            if len(s) >= 2:
                row.update({"sigma_s_mean_rad": float(s.mean()),
                            "sigma_s_sd_rad": float(s.std(ddof=1)),
                            "sigma_s_q025_rad": float(np.quantile(s, 0.025)),
                            "sigma_s_q975_rad": float(np.quantile(s, 0.975)),
                            "omega_s_mean": float(o.mean()), "omega_s_sd": float(o.std(ddof=1)),
                            "omega_s_mean_rad_s": float(o.mean()),
                            "omega_s_sd_rad_s": float(o.std(ddof=1))})
            d = float(delta["sigma_s_rad"][j])
            row.update({"sigma_s_delta_sd_rad": d,
                        "sigma_s_delta_lo_rad": nominal_sigma - 1.96 * d,
                        "sigma_s_delta_hi_rad": nominal_sigma + 1.96 * d,
                        "omega_s_delta_sd": float(delta["omega_s"][j]),
                        "omega_s_delta_sd_rad_s": float(delta["omega_s"][j])})
            mc = row.get("sigma_s_sd_rad", math.nan)
            row["disagree"] = bool(row["p_exists"] < 0.99 or not math.isfinite(d)
                                   or not math.isfinite(mc) or abs(d / mc - 1) > DISAGREE)
            rows.append(row)
        return pd.DataFrame(rows)

    def divergence(self) -> dict[str, float]:
        """Divergence angle: nominal, Monte Carlo mean/sd/interval, delta-method sd."""
        assert self.result_ is not None
        values = np.array([r["divergence_alpha_deg"] for r in self.result_.results[1:]
                           if r is not None], dtype=float)
        values = values[np.isfinite(values)]
        nominal = self.result_.results[0]
        return {"nominal_deg": float(nominal["divergence_alpha_deg"]) if nominal else math.nan,
                "mean_deg": float(values.mean()), "sd_deg": float(values.std(ddof=1)),
                "q025_deg": float(np.quantile(values, 0.025)),
                "q975_deg": float(np.quantile(values, 0.975)),
                "delta_sd_deg": float(self.delta_method()["divergence_alpha_deg"])}

    def result(self) -> UncertaintyResult:
        """The study's answer as a result object (after :meth:`run`)."""
        if self.result_ is None:
            raise ParameterError("run the study before asking for its result")
        if self.result_.results[0] is None:
            raise ParameterError(f"the nominal model failed: {self.result_.failures[0].error}")
        return UncertaintyResult(
            method=self.method, variant=self.variant, seed=self.seed,
            aircraft=str(self.aircraft_path), draws=len(self.result_.results) - 1,
            parameters=self.distribution.relative_sd, sources=list(self.distribution.sources),
            divergence=self.divergence(),
            failures=[{"index": f.index, "error": f.error} for f in self.result_.failures],
            summary=self.summary(), reused=self.result_.reused)

    def write(self, out: Path) -> dict[str, Any]:
        """``summary_<method>.csv`` and ``.json`` in ``out`` (atomically); returns the JSON."""
        return self.result().write(out)


@dataclass(frozen=True, repr=False)
class UncertaintyResult(Result):
    """The limit cycle's uncertainty: per alpha the nominal sigma_s, the Monte Carlo mean, sd
    and 95 % interval, the probability that a stable cycle exists and the delta-method band;
    the divergence angle with its interval.

    Attributes
    ----------
    summary : pandas.DataFrame
        One row per alpha (columns as in ``summary_<method>.csv``).
    divergence : dict
        ``nominal_deg, mean_deg, sd_deg, q025_deg, q975_deg, delta_sd_deg``.
    parameters : dict
        Relative sd of each uncertain parameter.
    failures : list of dict
        Draws that failed (index, error).
    """

    method: str
    variant: str
    seed: int
    aircraft: str
    draws: int
    parameters: dict[str, float]
    sources: list[str]
    divergence: dict[str, float]
    failures: list[dict[str, Any]]
    summary: pd.DataFrame
    reused: int = 0

    def to_dict(self) -> dict[str, Any]:
        """The JSON of ``summary_<method>.json`` (keys are a contract)."""
        return {"method": self.method, "variant": self.variant, "seed": self.seed,
                "aircraft": self.aircraft, "draws": self.draws, "parameters": self.parameters,
                "sources": self.sources, "divergence": self.divergence,
                "failures": self.failures,
                "alphas": self.summary.replace({np.nan: None}).to_dict(orient="records")}

    def to_frame(self) -> pd.DataFrame:
        """One row per alpha."""
        return self.summary.copy()

    def write(self, out: Path) -> dict[str, Any]:
        """``summary_<method>.csv`` and ``summary_<method>.json`` in ``out``; returns the JSON."""
        with atomic_write(out / f"summary_{self.method}.csv") as handle:
            self.summary.to_csv(handle, index=False, float_format="%.8g", lineterminator="\n")
        self.to_json(out / f"summary_{self.method}.json")
        return self.to_dict()

    def plot(self, ax: Any = None) -> Any:
        """sigma_s against alpha: nominal, Monte Carlo 95 % interval, delta-method band."""
        import matplotlib.pyplot as plt

        f = self.summary
        if ax is None:
            _, ax = plt.subplots(figsize=(6.5, 4))
        a = f["alpha_deg"]
        ax.plot(a, np.degrees(f["sigma_s_nominal_rad"]), "k-", label="nominal model")
        if "sigma_s_q025_rad" in f:
            ax.fill_between(a, np.degrees(f["sigma_s_q025_rad"]),
                            np.degrees(f["sigma_s_q975_rad"]), alpha=0.3,
                            label=f"Monte Carlo 95 % ({self.draws} draws, {self.method})")
        ax.plot(a, np.degrees(f["sigma_s_delta_lo_rad"]), "C3--", label="delta method 95 %")
        ax.plot(a, np.degrees(f["sigma_s_delta_hi_rad"]), "C3--")
        ax.set_xlabel("trimmed angle of attack [deg]")
        ax.set_ylabel("sideslip amplitude sigma_s [deg]")
        ax.grid(True, alpha=0.3)
        ax.legend()
        return figure_of(ax)

    def __repr__(self) -> str:
        d = self.divergence
        return (f"UncertaintyResult({self.variant}, {self.method}, {self.draws} draws: "
                f"divergence {d['nominal_deg']:.2f} deg, 95 % {d['q025_deg']:.2f}-"
                f"{d['q975_deg']:.2f})")


def distribution_from(sources: Sequence[Mapping[str, Any]], root: Path = Path(".")
                      ) -> RelativeCovariance:
    """Combine ``[[uncertainty.sources]]`` entries (``estimate`` or ``fit`` files)."""
    blocks = []
    for i, src in enumerate(sources):
        names = list(src["parameters"])
        if src.get("estimate"):
            blocks.append(from_estimate(root / src["estimate"], names,
                                        src.get("use", "corrected")))
        elif src.get("fit"):
            blocks.append(from_fit(root / src["fit"], names, float(src.get("alpha_deg", 0))))
        else:
            raise ParameterError(f"uncertainty.sources[{i}]: give 'estimate' or 'fit'")
    if not blocks:
        raise ParameterError("uncertainty.sources: at least one source is needed")
    return RelativeCovariance.combine(blocks)
