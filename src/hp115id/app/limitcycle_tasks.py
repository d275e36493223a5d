"""Tasks on limit cycles: ``limit-cycle``, ``oscillator``, ``sweep`` (against alpha, or an
amplitude map over a grid of derivatives), ``branch`` (continuation), ``extrapolate``."""

from __future__ import annotations

import math
from contextlib import nullcontext
from pathlib import Path
from typing import Any

import numpy as np

from hp115id.app import (
    DEG,
    Outcome,
    aircraft_from,
    count,
    finite,
    output,
    positive,
    writable,
    write_json,
    write_table_result,
)
from hp115id.errors import ParameterError


def _cycle_line(c: dict[str, Any]) -> str:
    return (f"  {'stable' if c['stable'] else 'unstable'} cycle: sideslip "
            f"{math.degrees(c['sigma_s_rad']):.2f} deg, {c['omega_s'] / (2 * math.pi):.3f} Hz;"
            f" bank {math.degrees(c['phi_amp']):.1f} deg, roll {c['p_amp']:.3f} rad/s at "
            f"{c['p_phase_deg']:.1f} deg, yaw {c['r_amp']:.4f} rad/s at "
            f"{c['r_phase_deg']:.1f} deg")


def limit_cycle(aircraft: str | Path | None = None, alpha_deg: float = 21.0,
                variant: str = "flight", method: str = "approx",
                out: str | Path | None = None) -> Outcome:
    """Dutch-roll limit cycles at one alpha: amplitude, frequency, stability, Table 2."""
    from hp115id.api import limit_cycles

    if out is not None:
        output(out, (".json",))
    result = limit_cycles(aircraft_from(aircraft), alpha_deg=alpha_deg, variant=variant,
                          method=method)
    summary = result.to_dict()
    lines = [f"{variant} at alpha = {alpha_deg:g} deg ({method}): R(0) = "
             f"{summary['R0']:.4g}, linear lambda = {summary['lambda0']:.4g} 1/s"]
    if not result.exists:
        lines.append(f"  {result.reason}")
    lines.extend(_cycle_line(c) for c in summary["cycles"])
    return Outcome(result, write_json(result, out), lines, json=summary)


def oscillator(file: str | Path, method: str = "approx", sigma_max: float = 10.0) -> Outcome:
    """Limit cycles of x'' + F(x, x') = 0 (Van der Pol, Rayleigh, wing rock, ...)."""
    from hp115id.limitcycle.oscillator import PolynomialOscillator

    positive(sigma_max, "--sigma-max")
    osc = PolynomialOscillator.from_toml(file)
    if method == "exact":
        cycles = osc.exact_cycles(sigma_max)
    else:
        cycles = [{**c, "peak": c["amplitude"]} for c in osc.averaged_cycles(sigma_max)]
    cycles = [{k: (float(v) if not isinstance(v, bool) else v) for k, v in c.items()}
              for c in cycles]
    out = {"exists": bool(cycles), "method": method, "cycles": cycles}
    lines = [f"{'stable' if c['stable'] else 'unstable'}: amplitude {c['amplitude']:.6f}"
             f", peak {c['peak']:.6f}, omega {c['omega']:.6f}" for c in cycles]
    return Outcome(out, [], lines or ["no limit cycle"], json=out)


def sweep(out: str | Path, aircraft: str | Path | None = None, variant: str = "flight",
          alpha_deg_from: float = 10.0, alpha_deg_to: float = 30.0, points: int = 41,
          method: str = "approx", grid: list[str] | None = None, jobs: int | None = None,
          scheduler: str | None = None, plot: str | Path | None = None,
          quiet: bool = False) -> Outcome:
    """Limit-cycle amplitude and frequency against alpha (Figs. 10 and 13), or over a grid
    of alpha and model derivatives (``grid``: an amplitude map, resumable)."""
    from hp115id.api import sweep_alpha

    output(out, (".csv",))
    count(points, "--points", 2)
    alphas_deg = np.linspace(finite(alpha_deg_from, "--alpha-deg-from"),
                             finite(alpha_deg_to, "--alpha-deg-to"), points)
    if plot is not None:
        writable(Path(plot).with_suffix(".png"))
    if grid:
        return _grid_sweep(aircraft, variant, method, alphas_deg, grid, Path(out), jobs,
                           scheduler, quiet)
    result = sweep_alpha(aircraft_from(aircraft), alpha_deg=alphas_deg, variant=variant,
                         method=method, progress=not quiet)
    written: list[Path] = []
    if plot is not None:  # the figure first: if it fails, no table is left behind
        from hp115id.report.figures import save_figure
        from hp115id.report.limitcycle_figures import amplitude_figure

        written += save_figure(amplitude_figure({f"{variant}, {method}": result}), plot)
    written = write_table_result(result, out) + written
    return Outcome(result, written, [f"wrote {out} ({len(result.frame)} rows)"])


def _grid_sweep(aircraft: str | Path | None, variant: str, method: str,
                alphas_deg: np.ndarray, grid: list[str], out: Path, jobs: int | None,
                scheduler: str | None, quiet: bool) -> Outcome:
    from hp115id.amplitude_map import grid_tasks, parse_grid, run_grid
    from hp115id.api import bundled_aircraft_path
    from hp115id.parallel import backend_for

    model_path = Path(aircraft) if aircraft is not None else bundled_aircraft_path()
    ac = aircraft_from(model_path)
    axes = [parse_grid(g) for g in grid]
    alpha_axes = [v for n, v in axes if n == "alpha_deg"]
    alphas = alpha_axes[0] if alpha_axes else alphas_deg.tolist()
    for a in (min(alphas), max(alphas)):
        ac.check_alpha(a * DEG)
    axes = [(n, v) for n, v in axes if n != "alpha_deg"]
    ac.scaled({n: 1.0 for n, _ in axes})  # unknown names fail here, before any work
    tasks = grid_tasks(model_path, variant, method, alphas, axes)
    backend = backend_for(jobs, scheduler)
    with backend if hasattr(backend, "__enter__") else nullcontext(backend):
        result = run_grid(tasks, out, backend, progress=not quiet)
    failures = [f"task {f.index} {f.task['factors']} failed: {f.error}"
                for f in result.failures]
    line = (f"wrote {out}: {len(tasks) - len(result.failures)} of {len(tasks)} grid "
            f"points x {len(alphas)} alphas ({result.reused} reused)")
    return Outcome(result, [out], [line], failures=failures)


def branch(out: str | Path, aircraft: str | Path | None = None, variant: str = "flight",
           alpha_deg_to: float | None = None, points: int = 100, step: float = 0.02,
           quiet: bool = False) -> Outcome:
    """Continuation of the limit cycles in alpha from the Hopf point (bifurcation diagram)."""
    from hp115id.limitcycle.continuation import continue_branch

    output(out, (".csv",))
    count(points, "--points", 2)
    positive(step, "--step")
    if alpha_deg_to is not None:
        finite(alpha_deg_to, "--alpha-deg-to")
    result = continue_branch(aircraft_from(aircraft), variant, alpha_deg_to, points, step,
                             progress=not quiet)
    written = write_table_result(result, out)
    folds = ", ".join(f"{f:.2f}" for f in result.folds_deg) or "none"
    return Outcome(result, written,
                   [f"wrote {out}: {len(result.frame)} orbits from the Hopf point at "
                    f"{result.hopf_alpha_deg:.2f} deg; folds at {folds} deg"])


def extrapolate(record: str | Path, channel: str = "beta", lowpass_hz: float | None = None,
                out_file: str | Path | None = None) -> Outcome:
    """Terminal amplitude of a growing oscillation: sqrt(3) x inflection, and a refined fit."""
    from hp115id.api import extrapolate as extrapolate_record

    if out_file is not None:
        output(out_file, (".json",), inputs=(record,))
    if lowpass_hz is not None:
        positive(lowpass_hz, "--lowpass-hz")
    result = extrapolate_record(Path(record), channel, lowpass_hz)
    out = result.to_dict()
    line = (f"{record} ({channel}): inflection {out['sigma_i']:.5g} at t = {out['t_i']:.1f} s;"
            f" sqrt(3) rule {out['sigma_s_sqrt3']:.5g} +- {out['sigma_s_sqrt3_sd']:.2g},"
            f" refined {out['sigma_s_refined']:.5g} +- {out['sigma_s_refined_sd']:.2g}"
            + (f", true {out['sigma_s_true']:.5g}" if out.get("sigma_s_true") else ""))
    return Outcome(result, write_json(result, out_file), [line], json=out)


def coupling_study(aircraft: str | Path | None = None, alpha_deg: float = 21.0,
                   variant: str = "flight", duration: float = 500.0,
                   out_file: str | Path | None = None, table: str | Path | None = None,
                   plot: str | Path | None = None, quiet: bool = False) -> Outcome:
    """What the averaging theory leaves out, one effect at a time: steady amplitudes of the
    coupled equations (hp115id.coupled) against the exact orbit of the paper's equations."""
    from hp115id.app.study_outputs import study_outputs, write_study
    from hp115id.coupling_effects import coupling_study as study

    finite(alpha_deg, "--alpha-deg")
    if not finite(duration, "--duration") >= 180.0:
        raise ParameterError(f"--duration must be >= 180 s (each run's last 120 s are "
                             f"measured), got {duration!r}")
    study_outputs(out_file, table, plot)
    result = study(aircraft_from(aircraft), alpha_deg * DEG, variant, duration,
                   progress=not quiet)
    written = write_study(result, out_file, table, plot, "%.4g")
    lines = [f"{r.case}: sideslip {r.sideslip_deg:.2f} deg ({r.over_theory:.2f} of the "
             f"theory's), {r.frequency_hz:.3f} Hz" for r in result.to_frame().itertuples()]
    lines.append(f"wrote {', '.join(str(w) for w in written)}" if written else "")
    return Outcome(result, written, [line for line in lines if line],
                   json=result.to_dict())
