"""``nearlimits envelope``, ``nearlimits fit`` and ``nearlimits figures``: Algorithm 1, the fitted
convex approximation and the paper's Figs. 2-7."""

from __future__ import annotations

from pathlib import Path

import typer

from .options import TIRE_HELP, VEHICLE_HELP
from .progress import progress_bar


def _speeds(text: str | None, field: str):
    from nearlimits.core import ParameterError

    if text is None:
        return None
    try:
        values = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise ParameterError(field, f"must be comma-separated numbers in m/s, got {text!r}") from None
    if not values:
        raise ParameterError(field, "must list at least one speed")
    return values


def _check_workers(workers: int) -> None:
    from nearlimits.core import ParameterError

    if not 1 <= workers <= 256:
        raise ParameterError("workers", f"must be in [1, 256], got {workers}")


def _check_samples(samples: int) -> None:
    from nearlimits.core import ParameterError
    from nearlimits.core.envelope import N_SAMPLES_RANGE

    if not N_SAMPLES_RANGE[0] <= samples <= N_SAMPLES_RANGE[1]:
        raise ParameterError("samples", f"must be in [{N_SAMPLES_RANGE[0]}, {N_SAMPLES_RANGE[1]}], got {samples}")


def run_figures(
    vehicle, out_dir: Path, n_samples: int, seed: int = 0, workers: int = 2, dask_address=None, progress=None
) -> dict:
    """Sample every condition Figs. 2-7 need (one sweep, shared conditions sampled once), fit the
    approximation, and write fig2..fig7 PNGs plus approximation.json into ``out_dir``."""
    import numpy as np

    from nearlimits.core.approximation import paper_approximation
    from nearlimits.core.fitting import fit_from_samples, ggv_csv
    from nearlimits.core.sweeps import COMPLETE_VY_MPS, FIG2_VX_MPS, FIG3_VY_MPS, FIG4_MU, FIT_VX_MPS, sweep
    from nearlimits.storage import write_json, write_text
    from nearlimits.web import figures

    fig6_vx = (10.0, 20.0, 30.0)
    fig6_vy = {vx: [f * vx for f in (-0.2, -0.1, 0.0, 0.1, 0.2)] for vx in fig6_vx}
    fig6_vy[20.0] = list(COMPLETE_VY_MPS)
    wanted = [(v, 0.0, 1.0) for v in FIT_VX_MPS + FIG2_VX_MPS]
    wanted += [(20.0, vy, 1.0) for vy in COMPLETE_VY_MPS + FIG3_VY_MPS]
    wanted += [(20.0, 0.0, mu) for mu in FIG4_MU]
    wanted += [(vx, vy, 1.0) for vx in fig6_vx for vy in fig6_vy[vx]]
    conditions = list(dict.fromkeys((float(a), float(b), float(c)) for a, b, c in wanted))
    results = sweep(vehicle, conditions, n_samples, seed, workers=workers, dask_address=dask_address, progress=progress)
    by = dict(zip(conditions, results, strict=True))

    fit = fit_from_samples(
        [by[(v, 0.0, 1.0)] for v in FIT_VX_MPS],
        [by[(20.0, vy, 1.0)] for vy in COMPLETE_VY_MPS],
        seed=seed,
        source=f"fit: {vehicle.name}, {n_samples} samples per condition, seed {seed}",
    )
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    n_label = f"{n_samples} samples"
    figures.save(
        figures.envelope_figure(
            [(f"$v_{{x,0}}$ = {v:g} m/s", by[(v, 0.0, 1.0)].accel) for v in FIG2_VX_MPS],
            f"Fig. 2: feasible accelerations, $v_{{y,0}}$ = 0, {n_label}",
        ),
        out_dir / "fig2_vx.png",
    )
    figures.save(
        figures.envelope_figure(
            [(f"$v_{{y,0}}$ = {vy:g} m/s", by[(20.0, vy, 1.0)].accel) for vy in FIG3_VY_MPS],
            f"Fig. 3: varying $v_{{y,0}}$ at $v_{{x,0}}$ = 20 m/s, {n_label}",
        ),
        out_dir / "fig3_vy.png",
    )
    figures.save(
        figures.envelope_figure(
            [(f"$\\mu$ = {mu:g}", by[(20.0, 0.0, mu)].accel) for mu in FIG4_MU],
            f"Fig. 4: varying $\\mu$ at 20 m/s, {n_label}",
        ),
        out_dir / "fig4_mu.png",
    )
    k = min(n_samples, 10_000)  # the paper's 10^4 points (a prefix of the same seeded draw)
    figures.save(
        figures.density_figure(by[(20.0, 0.0, 1.0)].accel[:k], by[(20.0, 0.0, 0.3)].accel[:k]),
        out_dir / "fig5_density.png",
    )
    # Convex boundaries for the complete sets: a union over a few discrete v_y0 leaves gaps between
    # its bands that the union over the continuous range does not have.
    groups = [
        (f"$v_{{x,0}}$ = {vx:g} m/s", np.concatenate([by[(vx, vy, 1.0)].accel for vy in fig6_vy[vx]])) for vx in fig6_vx
    ]
    figures.save(
        figures.envelope_figure(
            groups,
            f"Fig. 6: complete sets (union over $|v_{{y,0}}| \\leq 0.2 v_{{x,0}}$), {n_label}",
            ellipse=(fit.approximation.alpha_mps2, fit.approximation.beta_mps2),
            kind="convex",
        ),
        out_dir / "fig6_complete.png",
    )
    b = fit.ax_bounds
    figures.save(
        figures.ax_bounds_figure(
            b["v_mps"], b["ax_min_sampled"], b["ax_max_sampled"], fit.approximation, paper_approximation()
        ),
        out_dir / "fig7_ax_bounds.png",
    )
    write_json(out_dir / "approximation.json", fit.to_dict())
    write_text(out_dir / "ggv.csv", ggv_csv(fit.approximation))
    return fit.to_dict()


# register() is long because each command declares its typer options inline (one per flag, with its
# help text); the work of each command is a few lines calling storage and services.
def register(app: typer.Typer) -> None:
    @app.command()
    def envelope(
        vx: float = typer.Option(..., help="Initial longitudinal speed v_x0, m/s (0.5 to 100)."),
        vy: float = typer.Option(0.0, help="Initial lateral speed v_y0, m/s (|vy| <= vx)."),
        mu: float = typer.Option(1.0, help="Road friction coefficient (0.05 to 1.5)."),
        samples: int = typer.Option(100_000, help="Number of sampled controls (1 to 10^7)."),
        seed: int = typer.Option(0, help="Seed of the control draw (same seed, same samples)."),
        horizon: float = typer.Option(0.1, help="Time each control is held, s (0.01 to 1)."),
        vehicle: str | None = typer.Option(None, help=VEHICLE_HELP),
        tire: Path | None = typer.Option(None, help=TIRE_HELP),
        out: Path = typer.Option(
            ...,
            help="Output .npz: accel (N x 3: a_X, a_Y m/s^2, a_psi rad/s^2), "
            "controls (N x 3: T_f, T_r N m, delta rad).",
        ),
        double: bool = typer.Option(False, "--float64", help="Integrate in float64 instead of float32."),
    ) -> None:
        """Sample the feasible accelerations from one initial state (the paper's Algorithm 1)."""
        import numpy as np

        from nearlimits.core.envelope import check_condition, sample_envelope
        from nearlimits.storage import load_vehicle, write_npz

        car = load_vehicle(vehicle, tire)
        _check_samples(samples)
        check_condition(vx, vy, mu, samples, horizon)  # before the progress bar: a bad speed is one clean line
        with progress_bar("sampling", samples >= 20_000) as progress:
            s = sample_envelope(
                car, vx, vy, mu, samples, seed, horizon, dtype="float64" if double else "float32", progress=progress
            )
        write_npz(
            out,
            accel=s.accel,
            controls=s.controls,
            vx_mps=s.vx_mps,
            vy_mps=s.vy_mps,
            mu=s.mu,
            seed=s.seed,
            horizon_s=s.horizon_s,
            dt_s=s.dt_s,
            vehicle=s.vehicle_name,
        )
        a = s.accel
        typer.echo(
            f"wrote {out}: {s.n} samples, a_X [{a[:, 0].min():.2f}, {a[:, 0].max():.2f}] m/s^2, "
            f"max |a_Y| {np.abs(a[:, 1]).max():.2f} m/s^2, max |a_psi| {np.abs(a[:, 2]).max():.2f} rad/s^2"
        )

    @app.command()
    def fit(
        vehicle: str | None = typer.Option(None, help=VEHICLE_HELP),
        tire: Path | None = typer.Option(None, help=TIRE_HELP),
        samples: int = typer.Option(100_000, help="Samples per condition (the paper: 10^5)."),
        seed: int = typer.Option(0, help="Seed of the control draw."),
        mu: float = typer.Option(1.0, help="Road friction coefficient of the fit (0.05 to 1.5)."),
        vx_sweep: str | None = typer.Option(
            None, help="v_x0 values for the a_X polynomials, m/s, comma-separated (default 5,10,...,40)."
        ),
        vy_sweep: str | None = typer.Option(
            None, help="v_y0 values of the complete set at 20 m/s, comma-separated (default -4,-3,...,4)."
        ),
        workers: int = typer.Option(2, help="Local worker processes (1 = in this process)."),
        dask: str | None = typer.Option(
            None, help="Dask scheduler address (e.g. tcp://host:8786): run the sweep there."
        ),
        ggv: Path | None = typer.Option(
            None, help="Also write the g-g-v CSV (TUM global_racetrajectory_optimization format)."
        ),
        out: Path = typer.Option(..., help="Output JSON: alpha, beta, A, b, ax_min, ax_max, quality per condition."),
    ) -> None:
        """Fit the paper's convex approximation (ellipse, a_X bounds, polytope) to sampled envelopes."""
        from nearlimits.core.fitting import fit_approximation, ggv_csv
        from nearlimits.storage import load_vehicle, write_json, write_text

        car = load_vehicle(vehicle, tire)
        _check_samples(samples)
        _check_workers(workers)
        with progress_bar("sweeping") as progress:
            result = fit_approximation(
                car,
                samples,
                seed,
                mu,
                _speeds(vx_sweep, "vx_sweep"),
                _speeds(vy_sweep, "vy_sweep"),
                workers=workers,
                dask_address=dask,
                progress=progress,
            )
        write_json(out, result.to_dict())
        if ggv is not None:
            write_text(ggv, ggv_csv(result.approximation))
        ap = result.approximation
        complete = [q for q in result.quality if q["vy_mps"] == "complete"][0]
        typer.echo(
            f"wrote {out}: alpha {ap.alpha_mps2:.2f}, beta {ap.beta_mps2:.2f} m/s^2, b {[round(x, 2) for x in ap.b]}, "
            f"complete-set coverage {complete['coverage']:.3f}, false feasible {complete['false_feasible']:.3f}"
        )

    @app.command()
    def figures(
        out: Path = typer.Option(..., help="Output directory for fig2..fig7 PNGs, approximation.json and ggv.csv."),
        samples: int = typer.Option(100_000, help="Samples per condition (the paper: 10^5; Fig. 5 uses 10^4)."),
        seed: int = typer.Option(0, help="Seed of the control draw."),
        vehicle: str | None = typer.Option(None, help=VEHICLE_HELP),
        tire: Path | None = typer.Option(None, help=TIRE_HELP),
        workers: int = typer.Option(2, help="Local worker processes (1 = in this process)."),
        dask: str | None = typer.Option(None, help="Dask scheduler address: run the sweep there."),
    ) -> None:
        """Regenerate the paper's Figs. 2-7 (and the fit behind Figs. 6-7)."""
        from nearlimits.storage import load_vehicle

        car = load_vehicle(vehicle, tire)
        _check_samples(samples)
        _check_workers(workers)
        with progress_bar("sweeping") as progress:
            data = run_figures(car, out, samples, seed, workers, dask, progress)
        typer.echo(f"wrote Figs. 2-7 to {out} (alpha {data['alpha']:.2f}, beta {data['beta']:.2f} m/s^2)")
