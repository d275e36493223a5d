"""The ``hp115id`` command line (typer). Thin: parses, calls the library, prints.

Errors a user can cause print one line ``hp115id: error: ...`` on stderr and exit with code 2,
never a traceback.
"""

from __future__ import annotations

import json
import math
import sys
from enum import StrEnum
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import numpy as np
import typer
from typer.exceptions import Abort, Exit, TyperException

from hp115id.errors import HP115Error, ParameterError

if TYPE_CHECKING:  # imported where used: a stage's start-up is part of every `make all`
    from hp115id.aircraft import Aircraft

DEFAULT_AIRCRAFT = Path("data/raw/hp115/aircraft.toml")
DEG = math.pi / 180

app = typer.Typer(
    name="hp115id",
    help="Flight-test records to aerodynamic derivatives and Dutch-roll limit cycles (HP 115).",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
)

AircraftOpt = Annotated[Path, typer.Option("--aircraft", help="Aircraft TOML file.")]
AlphaOpt = Annotated[float, typer.Option("--alpha-deg", help="Trimmed angle of attack (deg).")]
VariantOpt = Annotated[
    str, typer.Option("--variant", help="Model variant: simulator (1/2 y_v) or flight.")
]
QuietOpt = Annotated[bool, typer.Option("--quiet", "-q", help="No progress bars.")]


def _load(path: Path) -> Aircraft:
    from hp115id.aircraft import Aircraft

    return Aircraft.from_toml(path)


def model_summary(aircraft: Aircraft, alpha_rad: float, variant: str) -> dict[str, Any]:
    """The JSON object of ``hp115id model --json`` (keys are a contract)."""
    from hp115id.dynamics import LateralDynamics
    from hp115id.modes import lateral_modes

    fc = aircraft.at(alpha_rad, variant)
    dyn = LateralDynamics.from_condition(fc)
    eig = sorted(dyn.eigenvalues(), key=lambda e: (-abs(e.imag), e.real))
    modes = lateral_modes(dyn)
    out: dict[str, Any] = {
        "aircraft": aircraft.name,
        "variant": variant,
        "alpha_deg": math.degrees(alpha_rad),
        "alpha_rad": alpha_rad,
        "V": fc.V, "rho": fc.rho, "m": fc.m, "Ix": fc.Ix, "Iz": fc.Iz, "Ixz": fc.Ixz,
        "S": fc.S, "s": fc.s, "g1": fc.g1, "g2": fc.g2,
        "y": fc.y.tolist(), "l": fc.l.tolist(), "n": fc.n.tolist(),
        "yp": fc.yp, "yr": fc.yr, "lp": fc.lp, "lr": fc.lr, "np": fc.np, "nr": fc.nr,
        "controls": fc.controls,
        "quartic": dyn.quartic().tolist(),
        "eigenvalues": [[float(e.real), float(e.imag)] for e in eig],
        "modes": [m.to_dict() for m in modes.modes],
    }
    return out


JsonOutOpt = Annotated[Path | None, typer.Option(
    "--out", help="Write the JSON object to this file (atomically) instead of printing.")]


def _wrote_json(obj: Any, out: Path | None) -> bool:
    """Write ``obj`` as JSON to ``out`` if given; whether it did."""
    if out is None:
        return False
    from hp115id.io import write_json_atomic

    write_json_atomic(out, obj)
    return True


@app.command()
def model(
    aircraft: AircraftOpt = DEFAULT_AIRCRAFT,
    alpha_deg: AlphaOpt = 19.0,
    variant: VariantOpt = "flight",
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
    out: JsonOutOpt = None,
) -> None:
    """The model at one alpha: numbers of Eqs. (1a)-(1e), the quartic of Eq. (2), the modes."""
    summary = model_summary(_load(aircraft), alpha_deg * DEG, variant)
    if _wrote_json(summary, out):
        return
    if as_json:
        typer.echo(json.dumps(summary, indent=2))
        return
    typer.echo(format_summary(summary))


def format_summary(summary: dict[str, Any]) -> str:
    """Readable text form of :func:`model_summary`."""
    lines = [
        f"{summary['aircraft']} ({summary['variant']}) at alpha = {summary['alpha_deg']:g} deg:"
        f" V = {summary['V']:.2f} m/s, rho = {summary['rho']:g} kg/m3",
        f"  y(beta) = {_odd(summary['y'])}   l(beta) = {_odd(summary['l'])}"
        f"   n(beta) = {_odd(summary['n'])}",
        "  yp = {yp:.4f}  yr = {yr:.4f}  lp = {lp:.4f}  lr = {lr:.4f}  np = {np:.4f}"
        "  nr = {nr:.4f}".format(**summary),
        "  quartic rows [a, b, c, d] per odd power of beta:",
    ]
    for k, row in enumerate(summary["quartic"]):
        lines.append(f"    beta^{2 * k + 1}: " + "  ".join(f"{v + 0.0: .6g}" for v in row))
    lines.append("  modes:")
    lines.append("    mode          eigenvalue [1/s]          f [Hz]   zeta"
                 "     t_half/t_double [s]")
    for m in summary["modes"]:
        t_hd = m["time_to_half_s"] if m["re"] < 0 else m["time_to_double_s"]
        tag = "half" if m["re"] < 0 else ("double" if m["re"] > 0 else "neutral")
        lines.append(
            f"    {m['mode']:<12}  {m['re']: .4f} {m['im']:+.4f}j    {m['frequency_hz']:6.3f}"
            f"   {m['damping_ratio']: .4f}   {t_hd:8.2f} ({tag})"
        )
    return "\n".join(lines)


def _odd(coeffs: list[float]) -> str:
    return " + ".join(f"{c:.4g} b^{2 * k + 1}" for k, c in enumerate(coeffs))


class InputKind(StrEnum):
    """Control-input shapes."""

    none = "none"
    doublet = "doublet"
    s3211 = "3211"
    multisine = "multisine"
    table = "table"


class Channel(StrEnum):
    """Control surfaces."""

    aileron = "aileron"
    rudder = "rudder"


def _parse_noise(items: list[str]) -> dict[str, float]:
    noise: dict[str, float] = {}
    for item in items:
        name, sep, value = item.partition("=")
        try:
            noise[name.strip()] = float(value)
        except ValueError:
            raise ParameterError(f"--noise {item!r}: expected CHANNEL=STD (SI units)") from None
        if not sep:
            raise ParameterError(f"--noise {item!r}: expected CHANNEL=STD (SI units)")
    return noise


def _read_input_table(path: Path) -> Any:
    from hp115id.inputs import Table

    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise ParameterError(f"--input-table {path}: cannot read ({exc})") from None
    if not lines:
        raise ParameterError(f"--input-table {path}: empty file")
    header = [h.strip() for h in lines[0].split(",")]
    if len(header) != 2 or not header[0].startswith("time") or not header[1].endswith(
        ("[deg]", "[rad]")
    ):
        raise ParameterError(
            f"--input-table {path}, line 1: expected header 'time[s],VALUE[deg]' or '...[rad]'"
        )
    scale = DEG if header[1].endswith("[deg]") else 1.0
    times, values = [], []
    for line_no, line in enumerate(lines[1:], 2):
        if not line.strip():
            continue
        cells = line.split(",")
        try:
            times.append(float(cells[0]))
            values.append(float(cells[1]) * scale)
        except (ValueError, IndexError):
            raise ParameterError(f"--input-table {path}, line {line_no}: two numbers expected") \
                from None
    return Table(tuple(times), tuple(values), source=str(path))


@app.command()
def simulate(
    out: Annotated[Path, typer.Option("--out", help="Output CSV (a JSON sidecar is written "
                                      "beside it).")],
    aircraft: AircraftOpt = DEFAULT_AIRCRAFT,
    alpha_deg: AlphaOpt = 12.0,
    variant: VariantOpt = "flight",
    duration: Annotated[float, typer.Option(help="Record length (s).")] = 60.0,
    dt: Annotated[float, typer.Option(help="Sample interval (s).")] = 0.05,
    beta0_deg: Annotated[float, typer.Option(help="Initial sideslip (deg).")] = 0.0,
    p0_dps: Annotated[float, typer.Option(help="Initial roll rate (deg/s).")] = 0.0,
    r0_dps: Annotated[float, typer.Option(help="Initial yaw rate (deg/s).")] = 0.0,
    phi0_deg: Annotated[float, typer.Option(help="Initial bank angle (deg).")] = 0.0,
    input_kind: Annotated[InputKind, typer.Option("--input", help="Control input shape.")]
    = InputKind.none,
    input_channel: Annotated[Channel, typer.Option(help="Surface the input drives.")]
    = Channel.rudder,
    input_amplitude_deg: Annotated[float, typer.Option(help="Input amplitude (deg).")] = 2.0,
    input_start: Annotated[float, typer.Option(help="Input start time (s).")] = 1.0,
    input_pulse: Annotated[float, typer.Option(
        help="Doublet pulse width, 3-2-1-1 unit, or multisine period (s).")] = 1.2,
    input_table: Annotated[Path | None, typer.Option(
        help="CSV 'time[s],VALUE[deg]' (or [rad]) for --input table.")] = None,
    noise: Annotated[list[str] | None, typer.Option(
        help="Measurement noise CHANNEL=STD in SI units (rad, rad/s, m/s2); repeatable.")]
    = None,
    turbulence_sigma: Annotated[float, typer.Option(
        help="Dryden side-gust intensity (m/s); 0 for none.")] = 0.0,
    turbulence_length: Annotated[float, typer.Option(help="Dryden scale length (m).")] = 533.0,
    alpha_final_deg: Annotated[float | None, typer.Option(
        help="Trim alpha at the end of a ramp (recovery run), deg.")] = None,
    alpha_ramp_start: Annotated[float, typer.Option(help="Alpha ramp start (s).")] = 0.0,
    alpha_ramp_duration: Annotated[float, typer.Option(help="Alpha ramp duration (s).")] = 0.0,
    seed: Annotated[int, typer.Option(help="Random seed (noise, turbulence).")] = 0,
    quiet: QuietOpt = False,
) -> None:
    """Fly the nonlinear equations and write a record (CSV with units + JSON sidecar)."""
    from hp115id import inputs as sig
    from hp115id.simulate import AlphaSchedule, Turbulence
    from hp115id.simulate import simulate as run

    ac = _load(aircraft)
    amp = input_amplitude_deg * DEG
    signal: Any = None
    if input_kind is InputKind.doublet:
        signal = sig.doublet(amp, input_start, input_pulse)
    elif input_kind is InputKind.s3211:
        signal = sig.multistep_3211(amp, input_start, input_pulse)
    elif input_kind is InputKind.multisine:
        signal = sig.Multisine(amp, input_start, input_pulse)
    elif input_kind is InputKind.table:
        if input_table is None:
            raise ParameterError("--input table needs --input-table FILE")
        signal = _read_input_table(input_table)
    schedule = None
    if alpha_final_deg is not None:
        schedule = AlphaSchedule(alpha_deg * DEG, alpha_final_deg * DEG, alpha_ramp_start,
                                 alpha_ramp_duration)
    result = run(
        ac, alpha_deg * DEG, variant, duration, dt,
        x0=(beta0_deg * DEG, p0_dps * DEG, r0_dps * DEG, phi0_deg * DEG, 0.0),
        aileron=signal if input_channel is Channel.aileron else None,
        rudder=signal if input_channel is Channel.rudder else None,
        turbulence=Turbulence(turbulence_sigma, turbulence_length) if turbulence_sigma else None,
        noise_std=_parse_noise(noise or []),
        alpha_schedule=schedule, seed=seed, aircraft_path=aircraft, progress=not quiet,
    )
    sidecar = result.write(out)
    if not quiet:
        typer.echo(f"wrote {out} and {sidecar} ({len(result.frame)} samples)")


@app.command()
def modes(
    out: Annotated[Path, typer.Option("--out", help="Output CSV, one row per alpha.")],
    aircraft: AircraftOpt = DEFAULT_AIRCRAFT,
    variant: VariantOpt = "flight",
    alpha_deg_from: Annotated[float, typer.Option(help="First alpha (deg).")] = 2.0,
    alpha_deg_to: Annotated[float, typer.Option(help="Last alpha (deg).")] = 32.0,
    points: Annotated[int, typer.Option(help="Number of alpha values.")] = 61,
    quiet: QuietOpt = False,
) -> None:
    """Linear modes against alpha (the paper's Fig. 12: frequency and damping)."""
    from hp115id.linear_sweep import mode_sweep

    if points < 2:
        raise ParameterError(f"--points must be >= 2, got {points}")
    ac = _load(aircraft)
    sweep = mode_sweep(ac, variant, np.linspace(alpha_deg_from, alpha_deg_to, points) * DEG,
                       progress=not quiet)
    sweep.write(out)
    if not quiet:
        zero = sweep.divergence_alpha_deg()
        where = f"{zero:.2f} deg" if zero is not None else "not in range"
        typer.echo(f"wrote {out}; Dutch-roll damping crosses zero at {where}")


@app.command("plot-modes")
def plot_modes(
    sweeps: Annotated[list[str], typer.Argument(help="LABEL=CSV written by `hp115id modes`.")],
    out: Annotated[Path, typer.Option("--out", help="Figure path without extension "
                                      "(PNG and SVG are written).")],
) -> None:
    """Figure of Dutch-roll frequency and damping against alpha (paper Fig. 12)."""
    from hp115id.report.figures import figure_from_files, save_figure

    files = _labelled(sweeps)
    for path in files.values():
        if not path.is_file():
            raise ParameterError(f"{path}: sweep file not found")
    for written in save_figure(figure_from_files("modes", files), out):
        typer.echo(f"wrote {written}")


class Method(StrEnum):
    """Limit-cycle method."""

    approx = "approx"
    exact = "exact"


def limit_cycle_summary(aircraft: Aircraft, alpha_rad: float, variant: str,
                        method: Method) -> dict[str, Any]:
    """The JSON object of ``hp115id limit-cycle --json`` (keys are a contract)."""
    from hp115id.dynamics import LateralDynamics
    from hp115id.limitcycle.lateral import predict_approx, predict_exact

    dyn = LateralDynamics.from_condition(aircraft.at(alpha_rad, variant))
    result = predict_exact(dyn) if method is Method.exact else predict_approx(dyn)
    out = result.to_dict()
    out.update({"alpha_deg": math.degrees(alpha_rad), "variant": variant})
    return out


@app.command("limit-cycle")
def limit_cycle(
    aircraft: AircraftOpt = DEFAULT_AIRCRAFT,
    alpha_deg: AlphaOpt = 21.0,
    variant: VariantOpt = "flight",
    method: Annotated[Method, typer.Option(help="approx: averaging (Eqs. 9-12); exact: "
                                           "periodic orbits by shooting.")] = Method.approx,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
    out: JsonOutOpt = None,
) -> None:
    """Dutch-roll limit cycles at one alpha: amplitude, frequency, stability, Table 2."""
    summary = limit_cycle_summary(_load(aircraft), alpha_deg * DEG, variant, method)
    if _wrote_json(summary, out):
        return
    if as_json:
        typer.echo(json.dumps(summary, indent=2))
        return
    typer.echo(f"{variant} at alpha = {alpha_deg:g} deg ({method.value}): R(0) = "
               f"{summary['R0']:.4g}, linear lambda = {summary['lambda0']:.4g} 1/s")
    if not summary["exists"]:
        typer.echo(f"  {summary['reason']}")
    for c in summary["cycles"]:
        typer.echo(
            f"  {'stable' if c['stable'] else 'unstable'} cycle: sideslip "
            f"{math.degrees(c['sigma_s_rad']):.2f} deg, {c['omega_s'] / (2 * math.pi):.3f} Hz;"
            f" bank {math.degrees(c['phi_amp']):.1f} deg, roll {c['p_amp']:.3f} rad/s at "
            f"{c['p_phase_deg']:.1f} deg, yaw {c['r_amp']:.4f} rad/s at "
            f"{c['r_phase_deg']:.1f} deg")


@app.command()
def oscillator(
    file: Annotated[Path, typer.Argument(help="TOML with [[term]] tables {x, v, coef}: "
                                         "F = sum coef x^x v^v in x'' + F(x, x') = 0.")],
    method: Annotated[Method, typer.Option(help="approx (harmonic balance) or exact.")]
    = Method.approx,
    sigma_max: Annotated[float, typer.Option(help="Largest amplitude searched.")] = 10.0,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
) -> None:
    """Limit cycles of x'' + F(x, x') = 0 (Van der Pol, Rayleigh, wing rock, ...)."""
    from hp115id.limitcycle.oscillator import PolynomialOscillator

    osc = PolynomialOscillator.from_toml(file)
    if method is Method.exact:
        cycles = osc.exact_cycles(sigma_max)
    else:
        cycles = [{**c, "peak": c["amplitude"]} for c in osc.averaged_cycles(sigma_max)]
    cycles = [{k: (float(v) if not isinstance(v, bool) else v) for k, v in c.items()}
              for c in cycles]
    out = {"exists": bool(cycles), "method": method.value, "cycles": cycles}
    if as_json:
        typer.echo(json.dumps(out, indent=2))
        return
    if not cycles:
        typer.echo("no limit cycle")
    for c in cycles:
        typer.echo(f"{'stable' if c['stable'] else 'unstable'}: amplitude {c['amplitude']:.6f}"
                   f", peak {c['peak']:.6f}, omega {c['omega']:.6f}")


JobsOpt = Annotated[int | None, typer.Option(
    "--jobs", help="Local worker processes (joblib); with --scheduler local, its workers.")]
SchedulerOpt = Annotated[str | None, typer.Option(
    "--scheduler", help="dask.distributed scheduler: tcp://HOST:PORT, or 'local' for a "
    "LocalCluster on 127.0.0.1 (needs the 'distributed' extra).")]


@app.command()
def sweep(
    out: Annotated[Path, typer.Option("--out", help="Output CSV, one row per alpha and cycle.")],
    aircraft: AircraftOpt = DEFAULT_AIRCRAFT,
    variant: VariantOpt = "flight",
    alpha_deg_from: Annotated[float, typer.Option(help="First alpha (deg).")] = 10.0,
    alpha_deg_to: Annotated[float, typer.Option(help="Last alpha (deg).")] = 30.0,
    points: Annotated[int, typer.Option(help="Number of alpha values.")] = 41,
    method: Annotated[Method, typer.Option(help="approx or exact.")] = Method.approx,
    grid: Annotated[list[str] | None, typer.Option(
        "--grid", help="PARAM=FROM:TO:N, repeatable: alpha_deg in degrees, any derivative "
        "(n3, yv, lp, ...) as factors on the model's value at every alpha. Makes an "
        "amplitude map (one row per grid point), resumable.")] = None,
    jobs: JobsOpt = None,
    scheduler: SchedulerOpt = None,
    plot: Annotated[Path | None, typer.Option(help="Also write a figure (PNG and SVG) at "
                                              "this path without extension.")] = None,
    quiet: QuietOpt = False,
) -> None:
    """Limit-cycle amplitude and frequency against alpha (paper Figs. 10 and 13), or over a
    grid of alpha and model derivatives (--grid)."""
    from hp115id.limitcycle.sweep import alpha_sweep

    if points < 2:
        raise ParameterError(f"--points must be >= 2, got {points}")
    ac = _load(aircraft)
    alphas = np.linspace(alpha_deg_from, alpha_deg_to, points) * DEG
    if grid:
        _grid_sweep(ac, aircraft, variant, method.value, alphas, grid, out, jobs, scheduler,
                    quiet)
        return
    for a in (alphas[0], alphas[-1]):
        ac.check_alpha(float(a))
    result = alpha_sweep(ac, variant, alphas, method.value, progress=not quiet)
    result.write(out)
    if plot is not None:
        from hp115id.report.figures import save_figure
        from hp115id.report.limitcycle_figures import amplitude_figure

        save_figure(amplitude_figure({f"{variant}, {method.value}": out}), plot)
    if not quiet:
        typer.echo(f"wrote {out} ({len(result.frame)} rows)")


def _grid_sweep(ac: Any, aircraft: Path, variant: str, method: str, alphas: np.ndarray,
                grid: list[str], out: Path, jobs: int | None, scheduler: str | None,
                quiet: bool) -> None:
    from contextlib import nullcontext

    from hp115id.limitcycle.grid import grid_tasks, parse_grid, run_grid
    from hp115id.parallel import backend_for

    axes = [parse_grid(g) for g in grid]
    alpha_axes = [v for n, v in axes if n == "alpha_deg"]
    alphas_deg = alpha_axes[0] if alpha_axes else np.degrees(alphas).tolist()
    for a in (min(alphas_deg), max(alphas_deg)):
        ac.check_alpha(a * DEG)
    axes = [(n, v) for n, v in axes if n != "alpha_deg"]
    ac.scaled({n: 1.0 for n, _ in axes})  # unknown names fail here, before any work
    tasks = grid_tasks(aircraft, variant, method, alphas_deg, axes)
    backend = backend_for(jobs, scheduler)
    with backend if hasattr(backend, "__enter__") else nullcontext(backend):
        result = run_grid(tasks, out, backend, progress=not quiet)
    for failure in result.failures:
        typer.echo(f"hp115id: task {failure.index} {failure.task['factors']} failed: "
                   f"{failure.error}", err=True)
    if not quiet:
        typer.echo(f"wrote {out}: {len(tasks) - len(result.failures)} of {len(tasks)} grid "
                   f"points x {len(alphas_deg)} alphas ({result.reused} reused)")
    if result.failures:
        raise typer.Exit(1)


@app.command()
def uncertainty(
    config: Annotated[Path, typer.Argument(help="Pipeline TOML with an [uncertainty] section.")],
    out: Annotated[Path, typer.Option("--out", help="Output folder.")],
    draws: Annotated[int | None, typer.Option(help="Monte Carlo draws (default: the "
                                              "config's).")] = None,
    method: Annotated[Method, typer.Option(help="approx (averaging) or exact orbits.")]
    = Method.approx,
    jobs: JobsOpt = None,
    scheduler: SchedulerOpt = None,
    seed: Annotated[int | None, typer.Option(help="Root seed (default: the config's).")]
    = None,
    restart: Annotated[bool, typer.Option(
        help="Discard draws stored by an earlier run with other settings (otherwise such a "
        "store is refused).")] = False,
    quiet: QuietOpt = False,
) -> None:
    """Carry the estimated derivatives' uncertainty to the limit cycle: sigma_s, omega_s and
    the divergence angle with 95 % intervals, the probability that a cycle exists, Monte
    Carlo beside the delta method. Draws stream to OUT/draws_<method>.jsonl: an interrupted
    run resumes."""
    from contextlib import nullcontext

    from hp115id.parallel import backend_for
    from hp115id.pipeline_config import PipelineConfig, expand
    from hp115id.uncertainty import UncertaintyStudy, distribution_from

    cfg = PipelineConfig.from_toml(config)
    if cfg.uncertainty is None or cfg.aircraft is None:
        raise ParameterError(f"{config}: needs 'aircraft' and an [uncertainty] section")
    unc = cfg.uncertainty
    dist = distribution_from([s.model_dump() for s in unc.sources])
    exact = method == Method.exact
    alphas = unc.exact_alpha_deg if exact else np.linspace(
        unc.alpha_deg_from, unc.alpha_deg_to, unc.points).tolist()
    study = UncertaintyStudy(expand(cfg.aircraft), unc.variant, dist, alphas, method.value,
                             unc.seed if seed is None else seed)
    n = draws or (unc.exact_draws if exact else unc.draws)
    store = out / f"draws_{method.value}.jsonl"
    if restart and store.exists() and not study.matches(store, n):
        store.unlink()
    backend = backend_for(jobs, scheduler)
    with backend if hasattr(backend, "__enter__") else nullcontext(backend):
        study.run(n, backend, store=store, progress=not quiet)
    summary = study.write(out)
    assert study.result_ is not None
    for failure in study.result_.failures:
        typer.echo(f"hp115id: draw {failure.index} failed: {failure.error}", err=True)
    if not quiet:
        d = summary["divergence"]
        typer.echo(f"wrote {out}/summary_{method.value}.csv, .json: {n} draws "
                   f"({study.result_.reused} reused); divergence {d['nominal_deg']:.2f} deg, "
                   f"95 % {d['q025_deg']:.2f}-{d['q975_deg']:.2f} "
                   f"(delta sd {d['delta_sd_deg']:.3f})")


@app.command()
def branch(
    out: Annotated[Path, typer.Option("--out", help="Output CSV, one row per orbit.")],
    aircraft: AircraftOpt = DEFAULT_AIRCRAFT,
    variant: VariantOpt = "flight",
    alpha_deg_to: Annotated[float | None, typer.Option(
        help="Stop when alpha passes this (deg); default the model's limit.")] = None,
    points: Annotated[int, typer.Option(help="Largest number of orbits.")] = 100,
    step: Annotated[float, typer.Option(help="Initial arclength step.")] = 0.02,
    quiet: QuietOpt = False,
) -> None:
    """Continuation of the limit cycles in alpha from the Hopf point (bifurcation diagram)."""
    from hp115id.limitcycle.continuation import continue_branch

    if points < 2:
        raise ParameterError(f"--points must be >= 2, got {points}")
    result = continue_branch(_load(aircraft), variant, alpha_deg_to, points, step,
                             progress=not quiet)
    from hp115id.io import atomic_write

    with atomic_write(out) as handle:
        result.frame.to_csv(handle, index=False, float_format="%.10g", lineterminator="\n")
    if not quiet:
        folds = ", ".join(f"{f:.2f}" for f in result.folds_deg) or "none"
        typer.echo(f"wrote {out}: {len(result.frame)} orbits from the Hopf point at "
                   f"{result.hopf_alpha_deg:.2f} deg; folds at {folds} deg")


class FigureKind(StrEnum):
    """Figures ``hp115id figure`` draws."""

    amplitude = "amplitude"
    branch = "branch"
    envelope = "envelope"
    table2 = "table2"
    extrapolation_table = "extrapolation-table"
    n3_comparison = "n3-comparison"
    derivatives = "derivatives"
    responses = "responses"
    uncertainty = "uncertainty"
    residuals = "residuals"
    estimates_table = "estimates-table"
    model_table = "model-table"


@app.command()
def figure(
    kind: Annotated[FigureKind, typer.Argument(help="amplitude (Figs. 10/13), branch "
                                               "(bifurcation diagram), envelope (Fig. 11), "
                                               "table2, extrapolation-table.")],
    out: Annotated[Path, typer.Option("--out", help="Path without extension (PNG + SVG; "
                                      "CSV + Markdown for table2).")],
    sweep_files: Annotated[list[str] | None, typer.Option(
        "--sweep", help="LABEL=CSV of `hp115id sweep` (amplitude).")] = None,
    branch_files: Annotated[list[str] | None, typer.Option(
        "--branch", help="LABEL=CSV of `hp115id branch` (amplitude, branch).")] = None,
    extrapolation_files: Annotated[list[Path] | None, typer.Option(
        "--extrapolation", help="JSON of `hp115id extrapolate --json` (amplitude, envelope)."
    )] = None,
    record: Annotated[Path | None, typer.Option(help="Growth record CSV (envelope).")] = None,
    approx_file: Annotated[Path | None, typer.Option(
        "--approx", help="JSON of `hp115id limit-cycle --method approx --json` (table2).")]
    = None,
    exact_file: Annotated[Path | None, typer.Option(
        "--exact", help="JSON of `hp115id limit-cycle --method exact --json` (table2).")]
    = None,
    title: Annotated[str, typer.Option(help="Figure title (amplitude).")] = "",
    prediction_files: Annotated[list[str] | None, typer.Option(
        "--prediction", help="LABEL=JSON of `hp115id predict-from-fits --json` (amplitude).")]
    = None,
    joint_fit: Annotated[Path | None, typer.Option(
        help="Joint Cn fit JSON of `hp115id fit-static --joint-alpha-degree` (n3-comparison).")]
    = None,
    estimate_files: Annotated[list[str] | None, typer.Option(
        "--estimate", help="LABEL=JSON of `hp115id estimate` with n1, n3 (n3-comparison).")]
    = None,
    record_files: Annotated[list[str] | None, typer.Option(
        "--records", help="LABEL=CSV of a record (responses).")] = None,
    reference: Annotated[Path | None, typer.Option(
        help="Published estimates CSV (estimates-table).")] = None,
    aircraft: AircraftOpt = DEFAULT_AIRCRAFT,
    alpha_deg: Annotated[float, typer.Option(help="Alpha of the comparison (deg).")] = 21.0,
    variant: VariantOpt = "flight",
) -> None:
    """Draw a figure or table from result files (reports/figures): the limit-cycle analysis
    (amplitude, branch, envelope, table2, extrapolation-table, n3-comparison), derivatives
    against alpha (--approx: the derivatives CSV), responses (--records), uncertainty
    (--approx/--exact: uncertainty summaries), residuals (--estimate: an output-error
    result), estimates-table (--estimate LABEL=JSON ..., --reference CSV)."""
    from hp115id.io import write_text_atomic
    from hp115id.report import limitcycle_figures as lf
    from hp115id.report.figures import save_figure

    sweeps = _labelled(sweep_files or [])
    branches = _labelled(branch_files or [])
    if kind is FigureKind.model_table:
        from hp115id.io import write_text_atomic
        from hp115id.report.comparison import model_table

        table = model_table(_load(aircraft), alpha_deg, variant)
        write_text_atomic(out.with_suffix(".csv"), table.to_csv(index=False))
        write_text_atomic(out.with_suffix(".md"), _markdown(table))
        return
    if kind in (FigureKind.derivatives, FigureKind.responses, FigureKind.uncertainty,
                FigureKind.residuals, FigureKind.estimates_table):
        _study_figure(kind, out, aircraft, variant, approx_file, exact_file, record_files,
                      estimate_files, reference)
        return
    if kind is FigureKind.amplitude:
        fig = lf.amplitude_figure(sweeps, branches, extrapolation_files or [], title,
                                  _labelled(prediction_files or []))
    elif kind is FigureKind.branch:
        fig = lf.branch_figure(branches)
    elif kind is FigureKind.envelope:
        if record is None or not extrapolation_files:
            raise ParameterError("figure envelope needs --record and --extrapolation")
        fig = lf.envelope_figure(record, extrapolation_files[0])
    else:
        if kind is FigureKind.n3_comparison:
            from hp115id.report.comparison import n3_comparison

            if joint_fit is None:
                raise ParameterError("figure n3-comparison needs --joint-fit")
            table = n3_comparison(_load(aircraft), alpha_deg, variant, joint_fit,
                                  _labelled(estimate_files or []))
        elif kind is FigureKind.extrapolation_table:
            if not extrapolation_files:
                raise ParameterError("figure extrapolation-table needs --extrapolation files")
            table = lf.extrapolation_table(extrapolation_files)
        elif approx_file is None or exact_file is None:
            raise ParameterError("figure table2 needs --approx and --exact")
        else:
            table = lf.table2(approx_file, exact_file)
        write_text_atomic(out.with_suffix(".csv"), table.to_csv(index=False,
                                                                float_format="%.4g"))
        write_text_atomic(out.with_suffix(".md"), _markdown(table))
        typer.echo(f"wrote {out.with_suffix('.csv')} and {out.with_suffix('.md')}")
        return
    for written in save_figure(fig, out):
        typer.echo(f"wrote {written}")


def _study_figure(kind: FigureKind, out: Path, aircraft: Path, variant: str,
                  approx_file: Path | None, exact_file: Path | None,
                  record_files: list[str] | None, estimate_files: list[str] | None,
                  reference: Path | None) -> None:
    from hp115id.io import write_text_atomic
    from hp115id.report import study_figures as sf
    from hp115id.report.figures import save_figure

    if kind is FigureKind.estimates_table:
        from hp115id.report.comparison import estimates_table

        table = estimates_table(_labelled(estimate_files or []), reference)
        write_text_atomic(out.with_suffix(".csv"), table.to_csv(index=False))
        write_text_atomic(out.with_suffix(".md"), _markdown(table))
        return
    if kind is FigureKind.derivatives:
        if approx_file is None:
            raise ParameterError("figure derivatives needs --approx DERIVATIVES.csv")
        fig = sf.derivatives_figure(approx_file, _load(aircraft), variant)
    elif kind is FigureKind.responses:
        if not record_files:
            raise ParameterError("figure responses needs --records LABEL=CSV ...")
        fig = sf.responses_figure(_labelled(record_files))
    elif kind is FigureKind.uncertainty:
        if approx_file is None:
            raise ParameterError("figure uncertainty needs --approx summary_approx.csv")
        fig = sf.uncertainty_figure(approx_file, exact_file)
    else:
        estimates = list(_labelled(estimate_files or []).values())
        if not estimates:
            raise ParameterError("figure residuals needs --estimate LABEL=JSON")
        fig = sf.residuals_figure(estimates[0])
    save_figure(fig, out)


@app.command()
def derivatives(
    config: Annotated[Path, typer.Argument(help="Pipeline TOML with a [derivatives] section.")],
    out: Annotated[Path, typer.Option("--out", help="Output CSV.")],
    quiet: QuietOpt = False,
) -> None:
    """Derivatives against alpha from every method on the pipeline's Dutch-roll records,
    beside the model's truth (one row per record, method and parameter)."""
    from hp115id.estimation.alpha_sweep import estimates_over_alpha
    from hp115id.io import atomic_write
    from hp115id.pipeline_config import PipelineConfig

    frame = estimates_over_alpha(PipelineConfig.from_toml(config), progress=not quiet)
    with atomic_write(out) as handle:
        frame.to_csv(handle, index=False, float_format="%.8g", lineterminator="\n")
    if not quiet:
        failed = frame[frame["error"].fillna("") != ""]
        typer.echo(f"wrote {out}: {len(frame) - len(failed)} estimates"
                   + (f", {len(failed)} method failures" if len(failed) else ""))


@app.command()
def report(
    config: Annotated[Path, typer.Argument(help="Pipeline TOML with a [report] section.")],
    headline: Annotated[Path | None, typer.Option(
        help="Also write the headline table as Markdown here.")] = None,
    quiet: QuietOpt = False,
) -> None:
    """Write the pipeline's HTML report (self-contained, figures as SVG) and PDF report from
    the files its stages wrote."""
    from hp115id.pipeline import Pipeline
    from hp115id.report.content import gather, headline_markdown
    from hp115id.report.render import render_html, render_pdf

    pipe = Pipeline.load(config)
    content = gather(pipe)
    assert pipe.config.report is not None
    html, pdf = Path(pipe.config.report.html), Path(pipe.config.report.pdf)
    render_html(content, html)
    pages = render_pdf(content, pdf)
    if headline is not None:
        from hp115id.io import write_text_atomic

        write_text_atomic(headline, headline_markdown(content))
    if not quiet:
        typer.echo(f"wrote {html} ({len(content.figures)} figures, {len(content.tables)} "
                   f"tables) and {pdf} ({pages} pages)")


def _labelled(items: list[str]) -> dict[str, Path]:
    files: dict[str, Path] = {}
    for item in items:
        label, sep, path = item.partition("=")
        if not sep:
            raise ParameterError(f"{item!r}: expected LABEL=FILE")
        files[label] = Path(path)
    return files


def _markdown(table: Any) -> str:
    header = "| " + " | ".join(table.columns) + " |\n|" + "---|" * len(table.columns) + "\n"
    body = "".join("| " + " | ".join(f"{v:.4g}" if isinstance(v, float) else str(v)
                                     for v in row) + " |\n" for row in table.itertuples(
                                         index=False))
    return header + body


@app.command()
def extrapolate(
    record: Annotated[Path, typer.Argument(help="Record CSV with unit headers (time[s], ...).")],
    channel: Annotated[str, typer.Option(help="Channel whose envelope is extrapolated.")]
    = "beta",
    lowpass_hz: Annotated[float | None, typer.Option(
        help="Zero-phase low-pass before peak picking (Hz); default 3x the record's dominant "
        "frequency.")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
    out_file: JsonOutOpt = None,
) -> None:
    """Terminal amplitude of a growing oscillation: sqrt(3) x inflection, and a refined fit."""
    from hp115id.limitcycle.record import extrapolate_record

    out = extrapolate_record(record, channel, lowpass_hz).to_dict()
    if out.get("alpha_deg") is None:
        out.pop("alpha_deg", None)
    if _wrote_json(out, out_file):
        return
    if as_json:
        typer.echo(json.dumps(out, indent=2))
        return
    typer.echo(f"{record} ({channel}): inflection {out['sigma_i']:.5g} at t = {out['t_i']:.1f} s;"
               f" sqrt(3) rule {out['sigma_s_sqrt3']:.5g} +- {out['sigma_s_sqrt3_sd']:.2g},"
               f" refined {out['sigma_s_refined']:.5g} +- {out['sigma_s_refined_sd']:.2g}"
               + (f", true {out['sigma_s_true']:.5g}" if out.get("sigma_s_true") else ""))


def _pairs(items: list[str] | None, flag: str) -> dict[str, str]:
    out: dict[str, str] = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        if not sep or not key.strip() or not value.strip():
            raise ParameterError(f"{flag} {item!r}: expected KEY=VALUE")
        out[key.strip()] = value.strip()
    return out


@app.command()
def ingest(
    src: Annotated[Path, typer.Argument(help="Raw record or table, or a pipeline TOML with "
                                        "[[ingest]] entries.")],
    out: Annotated[Path | None, typer.Option("--out", help="Processed CSV (a JSON sidecar "
                                             "is written beside it).")] = None,
    fmt: Annotated[str, typer.Option("--format", help="auto, csv, wpd-json, wpd-csv, asc, "
                                     "mat, or static (tunnel table).")] = "auto",
    mapping: Annotated[list[str] | None, typer.Option(
        "--map", help="COL=CHANNEL (header, 1-based column or dataset name); repeatable.")]
    = None,
    units: Annotated[list[str] | None, typer.Option(
        "--units", help="COL=UNIT where the file does not say; repeatable.")] = None,
    dt: Annotated[float | None, typer.Option("--dt", help="Resample onto this step (s).")]
    = None,
    max_gap: Annotated[float | None, typer.Option(help="Largest gap allowed (s).")] = None,
    require: Annotated[list[str] | None, typer.Option(
        help="Channel that must be present; repeatable.")] = None,
    check: Annotated[bool, typer.Option(help="Print the lateral data-compatibility check.")]
    = False,
    kinematics: Annotated[str, typer.Option(
        help="Kinematics of the check: euler, or paper (Eqs. 1a, 1d as the HP 115 "
        "simulator flies them).")] = "euler",
    quiet: QuietOpt = False,
) -> None:
    """Read a raw record into SI units on a uniform time base, with provenance."""
    from hp115id.records.ingest import IngestOptions, ingest_config, ingest_one

    if src.suffix.lower() == ".toml":
        for written in ingest_config(src, progress=not quiet):
            if not quiet:
                typer.echo(f"wrote {written}")
        return
    if out is None:
        raise ParameterError("--out FILE is required (or give a pipeline TOML)")
    options = IngestOptions(format=fmt, mapping=_pairs(mapping, "--map"),
                            units=_pairs(units, "--units"), dt_s=dt, max_gap_s=max_gap,
                            require=tuple(require or ()))
    if kinematics not in ("euler", "paper"):
        raise ParameterError(f"--kinematics must be euler or paper, got {kinematics!r}")
    sidecar, report = ingest_one(src, out, options, compat=check, kinematics=kinematics)
    if not quiet:
        typer.echo(f"wrote {out} and {sidecar}")
    if report is not None:
        typer.echo(json.dumps(report, indent=2))


@app.command("fit-static")
def fit_static(
    table: Annotated[Path, typer.Argument(help="Static table: raw CSV with unit headers "
                                          "(alpha[deg], beta[deg], CY, Cl, Cn) or ingested.")],
    coefficient: Annotated[str, typer.Option(help="Cn, CY or Cl.")] = "Cn",
    degree: Annotated[str, typer.Option(help="1, 3, 5 or auto (lowest BIC).")] = "auto",
    constraint: Annotated[list[str] | None, typer.Option(
        help="Named constraint, e.g. 'n3>=1e-4' or 'slope>=0[0:0.35]'; repeatable.")] = None,
    joint_alpha_degree: Annotated[int | None, typer.Option(
        help="Fit all alphas at once, coefficients polynomial in alpha of this degree.")]
    = None,
    bootstrap: Annotated[int, typer.Option(help="Bootstrap resamples for the stderr.")] = 200,
    out: Annotated[Path | None, typer.Option(
        help="Fits JSON (default data/processed/fits/<table>_<coefficient>.json).")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print the fits as JSON.")] = False,
) -> None:
    """Constrained odd-polynomial fits of a tunnel coefficient against sideslip (cvxpy)."""
    from hp115id.nonlinear.table_fits import fit_joint, fit_per_alpha, write_fits
    from hp115id.records.ingest import IngestOptions, ingest_static_table

    if coefficient not in ("Cn", "CY", "Cl"):
        raise ParameterError(f"--coefficient must be Cn, CY or Cl, got {coefficient!r}")
    if degree not in ("1", "3", "5", "auto"):
        raise ParameterError(f"--degree must be 1, 3, 5 or auto, got {degree!r}")
    deg: int | str = degree if degree == "auto" else int(degree)
    data = ingest_static_table(table, IngestOptions(format="static"))
    cons = tuple(constraint or ())
    if joint_alpha_degree is not None:
        if deg == "auto":
            raise ParameterError("--joint-alpha-degree needs --degree 1, 3 or 5")
        fits = [fit_joint(data, coefficient, int(deg), joint_alpha_degree, cons, bootstrap)]
    else:
        fits = fit_per_alpha(data, coefficient, deg, cons, bootstrap)
    target = out or Path("data/processed/fits") / f"{table.stem}_{coefficient}.json"
    write_fits(target, fits, data, {"coefficient": coefficient, "degree": degree,
                                    "constraints": list(cons),
                                    "joint_alpha_degree": joint_alpha_degree})
    if as_json:
        typer.echo(json.dumps({"fits": fits}, indent=2))
        return
    for fit in fits:
        where = f"alpha = {fit['alpha_deg']:g} deg" if fit["alpha_deg"] is not None else "joint"
        coeffs = ", ".join(f"{k} = {v}" for k, v in fit["coefficients"].items())
        typer.echo(f"{where}: degree {fit['degree']}: {coeffs}")
        for note in fit["active_constraints"]:
            typer.echo(f"  {note}")
    typer.echo(f"wrote {target}")


@app.command("predict-from-fits")
def predict_from_fits_cmd(
    fits: Annotated[list[Path], typer.Argument(help="Fits JSON files (Cn, and CY/Cl).")],
    aircraft: AircraftOpt = DEFAULT_AIRCRAFT,
    variant: VariantOpt = "flight",
    method: Annotated[Method, typer.Option(help="approx or exact.")] = Method.approx,
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON.")] = False,
    out: JsonOutOpt = None,
) -> None:
    """Limit cycles predicted from fitted polynomials over the fitted alpha range."""
    from hp115id.nonlinear.predict import predict_from_fits
    from hp115id.nonlinear.table_fits import read_fits

    rows = predict_from_fits(_load(aircraft), variant, [read_fits(f) for f in fits],
                             method.value)
    if _wrote_json({"predictions": rows}, out):
        return
    if as_json:
        typer.echo(json.dumps({"predictions": rows}, indent=2))
        return
    for r in rows:
        if r["exists"]:
            typer.echo(f"alpha = {r['alpha_deg']:g} deg: sideslip amplitude "
                       f"{math.degrees(r['sigma_s_rad']):.2f} deg (model "
                       f"{math.degrees(r['model_sigma_s_rad'] or float('nan')):.2f}), bank "
                       f"{math.degrees(r['phi_amp']):.1f} deg")
        else:
            typer.echo(f"alpha = {r['alpha_deg']:g} deg: no stable limit cycle")


class EstimationMethod(StrEnum):
    """Estimation methods."""

    timevector = "timevector"
    ee = "ee"
    oe = "oe"
    ekf = "ekf"
    fem = "fem"


@app.command()
def estimate(
    config: Annotated[Path, typer.Argument(help="Pipeline TOML (pipelines/*.toml).")],
    method: Annotated[EstimationMethod, typer.Option(help="Estimation method.")]
    = EstimationMethod.ee,
    record: Annotated[str | None, typer.Option(help="Record name (default: the method's).")]
    = None,
    out: Annotated[Path | None, typer.Option(
        help="Full result JSON (default data/processed/<pipeline>/estimate_<method>.json).")]
    = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print the result as JSON.")] = False,
    use: Annotated[list[str] | None, typer.Option(
        "--use", help="METHOD=RESULT.json: an earlier result this method starts from (its "
        "start_from, noise from oe or fem) instead of running that method again.")] = None,
    quiet: QuietOpt = False,
) -> None:
    """Estimate aerodynamic derivatives from a pipeline's records."""
    from hp115id.estimation.result import EstimationResult
    from hp115id.estimation.run import run_estimate
    from hp115id.io import write_json_atomic
    from hp115id.pipeline_config import PipelineConfig

    cfg = PipelineConfig.from_toml(config)
    earlier = {m: EstimationResult.read(path) for m, path in _labelled(use or []).items()}
    result = run_estimate(cfg, method.value, record, progress=not quiet, earlier=earlier)
    target = out or Path("data/processed") / cfg.name / f"estimate_{method.value}.json"
    full = {**result.to_dict(), "covariance": result.covariance.to_dict(),
            "extra": result.extra}
    write_json_atomic(target, full)
    if not result.converged:
        typer.echo(f"hp115id: warning: {result.method} did not converge in "
                   f"{result.iterations} iterations (the result is written, marked "
                   "converged: false); try other start values, bounds or more iterations",
                   err=True)
    if as_json:
        typer.echo(json.dumps(result.to_dict(), indent=2))
        return
    if quiet:
        return
    for name, p in result.estimates.items():
        typer.echo(f"{name:>10} = {p['value']: .5f}  se {p['se']:.5f}  "
                   f"corrected {p['se_corrected']:.5f}")
    typer.echo(f"wrote {target}")


@app.command("bundle-data")
def bundle_data(
    aircraft: AircraftOpt = DEFAULT_AIRCRAFT,
    out: Annotated[Path, typer.Option("--out", help="Folder for the records.")]
    = Path("data/raw/hp115"),
    quiet: QuietOpt = False,
) -> None:
    """Regenerate the bundled synthetic records and tables (what `make data` runs)."""
    from hp115id.datasets import write_bundle

    files = write_bundle(_load(aircraft), aircraft, out, progress=not quiet)
    if not quiet:
        typer.echo(f"wrote {len(files)} files and {out / 'MANIFEST.sha256'}")


@app.command("verify-data")
def verify_data(
    folder: Annotated[Path, typer.Argument(help="Folder with a MANIFEST.sha256.")]
    = Path("data/raw/hp115"),
    out: Annotated[Path | None, typer.Option(
        "--out", help="Also write the result line to this file.")] = None,
) -> None:
    """Check the bundled raw data against their manifest (raw data are never modified)."""
    from hp115id.datasets import verify_manifest

    count = verify_manifest(folder)
    line = f"{folder}: {count} files match {folder / 'MANIFEST.sha256'}"
    if out is not None:
        from hp115id.io import write_text_atomic

        write_text_atomic(out, line + "\n")
    typer.echo(line)


def command_options(name: str) -> set[str]:
    """The flags a command takes (empty for an unknown command)."""
    group = typer.main.get_command(app)
    command = getattr(group, "commands", {}).get(name)
    if command is None:
        return set()
    return {opt for p in command.params for opt in getattr(p, "opts", [])}


def invoke(argv: list[str]) -> None:
    """Run one command in this process (the pipeline's stages); user errors are raised as
    :class:`HP115Error`, a bad flag as :class:`ParameterError`."""
    try:
        result = app(args=argv, standalone_mode=False)
    except TyperException as exc:
        raise ParameterError(f"hp115id {' '.join(argv[:1])}: {exc.format_message()}") from None
    except Exit as exc:
        if exc.exit_code:
            raise ParameterError(f"hp115id {' '.join(argv[:1])} exited with code "
                                 f"{exc.exit_code}") from None
        return
    if isinstance(result, int) and result:
        raise ParameterError(f"hp115id {' '.join(argv[:1])} exited with code {result}")


@app.command()
def run(
    config: Annotated[Path, typer.Argument(help="Pipeline TOML (pipelines/*.toml).")],
    stage: Annotated[list[str] | None, typer.Option(
        "--stage", help="Run only this stage (repeatable).")] = None,
    force: Annotated[bool, typer.Option(help="Run even if up to date.")] = False,
    makefile: Annotated[bool, typer.Option(
        "--makefile", help="Print the stages as Make rules instead of running them.")] = False,
    list_stages: Annotated[bool, typer.Option("--list", help="List the stages.")] = False,
    summary: Annotated[bool, typer.Option(
        "--summary", help="Print each stage's last run (what, how long, where) and stop.")]
    = False,
    quiet: QuietOpt = False,
) -> None:
    """Run every out-of-date stage of a pipeline (what `make all` does), then print one line
    per stage: what ran, how long, where the output is."""
    from hp115id.pipeline import Pipeline, summary_lines

    pipe = Pipeline.load(config)
    if makefile:
        typer.echo(pipe.makefile())
        return
    if list_stages:
        for s in pipe.stages.values():
            typer.echo(f"{s.name}: {s.out}  <- {s.command}")
        return
    if summary:
        for line in summary_lines(pipe.last_runs()):
            typer.echo(line)
        return
    reports = pipe.run(stage or (), force, quiet)
    if not quiet or any(r.status == "failed" for r in reports):
        for line in summary_lines(reports):
            typer.echo(line, err=any(r.status == "failed" for r in reports))
    failed = [r for r in reports if r.status == "failed"]
    if failed:
        raise ParameterError(f"stage {failed[0].name}: {failed[0].message}")


def main(argv: list[str] | None = None) -> None:
    """Entry point: run the app; user errors become one line on stderr and exit code 2."""
    try:
        app(args=argv, standalone_mode=False)
    except HP115Error as exc:
        typer.echo(f"hp115id: error: {exc}", err=True)
        sys.exit(2)
    except TyperException as exc:
        typer.echo(f"hp115id: error: {exc.format_message()}", err=True)
        sys.exit(2)
    except Abort:
        typer.echo("hp115id: aborted", err=True)
        sys.exit(130)
    except Exit as exc:
        sys.exit(exc.exit_code)
    sys.exit(0)
