"""The ``uncertainty`` task: a pipeline file's ``[uncertainty]`` study."""

from __future__ import annotations

from contextlib import nullcontext
from pathlib import Path

import numpy as np

from hp115id.app import MAX_ITEMS, Outcome, count, writable
from hp115id.errors import ParameterError


def uncertainty(config: str | Path, out: str | Path, draws: int | None = None,
                method: str = "approx", jobs: int | None = None, scheduler: str | None = None,
                seed: int | None = None, restart: bool = False, quiet: bool = False
                ) -> Outcome:
    """Carry the estimated derivatives' uncertainty to the limit cycle (Monte Carlo beside
    the delta method); the draws stream to ``OUT/draws_<method>.jsonl`` and resume."""
    from hp115id.parallel import backend_for
    from hp115id.pipeline_config import PipelineConfig
    from hp115id.uncertainty import UncertaintyStudy, distribution_from

    if draws is not None:
        count(draws, "--draws", 2, MAX_ITEMS)
    if jobs is not None:
        count(jobs, "--jobs", 1, 1024)
    if method not in ("approx", "exact"):
        raise ParameterError(f"--method must be approx or exact, got {method!r}")
    writable(Path(out) / f"summary_{method}.csv")
    cfg = PipelineConfig.from_toml(config)
    if cfg.uncertainty is None or cfg.aircraft is None:
        raise ParameterError(f"{config}: needs 'aircraft' and an [uncertainty] section")
    unc = cfg.uncertainty
    sources = [{**s.model_dump(),
                "estimate": str(cfg.resolve(s.estimate)) if s.estimate else None,
                "fit": str(cfg.resolve(s.fit)) if s.fit else None} for s in unc.sources]
    dist = distribution_from(sources)
    exact = method == "exact"
    alphas = unc.exact_alpha_deg if exact else np.linspace(
        unc.alpha_deg_from, unc.alpha_deg_to, unc.points).tolist()
    study = UncertaintyStudy(cfg.resolve(cfg.aircraft), unc.variant, dist, alphas, method,
                             unc.seed if seed is None else seed)
    n = draws or (unc.exact_draws if exact else unc.draws)
    folder = Path(out)
    store = folder / f"draws_{method}.jsonl"
    if restart and store.exists() and not study.matches(store, n):
        store.unlink()
    backend = backend_for(jobs, scheduler)
    with backend if hasattr(backend, "__enter__") else nullcontext(backend):
        study.run(n, backend, store=store, progress=not quiet)
    assert study.result_ is not None
    if study.result_.results[0] is None:  # the nominal model failed: nothing to summarise
        if all(r is None for r in study.result_.results):
            store.unlink(missing_ok=True)  # no draw worth resuming from
        first = study.result_.failures[0]
        return Outcome(None, [], [], failures=[
            f"the nominal model failed ({first.error}); "
            f"{len(study.result_.failures)} of {n + 1} draws failed"])
    result = study.result()
    result.write(folder)
    d = result.divergence
    line = (f"wrote {folder}/summary_{method}.csv, .json: {n} draws ({result.reused} reused);"
            f" divergence {d['nominal_deg']:.2f} deg, 95 % {d['q025_deg']:.2f}-"
            f"{d['q975_deg']:.2f} (delta sd {d['delta_sd_deg']:.3f})")
    failures = [f"draw {f['index']} failed: {f['error']}" for f in result.failures]
    return Outcome(result, [folder / f"summary_{method}.csv",
                            folder / f"summary_{method}.json"], [line], failures=failures)
