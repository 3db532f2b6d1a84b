"""`pdfrac study accuracy`: error against cost for every knob of a run, on the seed's plate.

Each variant of the paper's plate (0.3e9 N/m^3: branching; 0.2e9: straight crack) runs
in a child process (its wall time and peak memory are its own) and is read back from its
run file; errors are against the finest affordable reference (h = 1 mm; in --quick,
h = 2 mm with dt at half the limit in float64).
"""

import dataclasses
import math
import os
import sys
import tempfile

import numpy as np

from .._child import run_child
from ._plot import plot_accuracy

_CHILD = r"""
import json, resource, sys, warnings
import jax
from pdfrac_jax.scene import Scene
scene = Scene.from_toml(sys.argv[1])
if scene.precision == "float64":
    jax.config.update("jax_enable_x64", True)
warnings.simplefilter("ignore")  # inexact save times: frames at the nearest steps
import pdfrac_jax as pf
setup = scene.build()
sol = pf.solve(setup, output=sys.argv[2])
print("RESULT " + json.dumps(dict(
    wall_s=sol.wall_time, compile_s=sol.compile_time, ms_per_step=sol.ms_per_step,
    n_steps=setup.n_steps, dt=setup.dt, dt_limit=setup.dt_limit,
    nodes=int(setup.simulation.lattice.n_nodes),
    peak_rss=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024)))
"""


@dataclasses.dataclass(frozen=True)
class Variant:
    """One point of the study: a knob, its setting, and the scene changes it makes."""

    knob: str
    label: str
    spacing: float = 2e-3  # m
    ratio: float = 3.0  # m = eps / h
    dt_fraction: float | None = None  # dt / limit (None: the seed's 5e-7 s x h / 2 mm, 93%)
    precision: str = "float32"
    influence: str = "linear"
    break_ratio: float = 3.0
    damage_every: float = 5e-6  # s
    cost_only: bool = False

    def scene(self, force: float):
        from ..scene import Scene, load_scene

        d = load_scene("paper_branching").to_dict()
        d["grid"] = {"spacing": self.spacing, "horizon": self.ratio * self.spacing}
        for i, load in enumerate(d["load"]):
            load["force"] = [0.0, force if i == 0 else -force]
        d["precision"] = self.precision
        d["model"] = {**d["model"], "influence": self.influence, "break_ratio": self.break_ratio}
        # dt exactly at its fraction of the limit (save times then fall on the nearest steps)
        d["time"] = {"end": 900e-6, "dt": 5e-7 * self.spacing / 2e-3}
        if self.dt_fraction is not None:
            d["time"]["dt"] = self.dt_fraction * _limit(Scene.from_dict(d))
        d["output"] = {
            "every": 100e-6,
            "fields": ["damage"],
            "extra": [{"every": self.damage_every, "fields": ["damage"]}],
        }
        return Scene.from_dict(d)


DEFAULT = Variant("baseline", "h = 2 mm, m = 3, dt = 0.93 limit, float32 (the seed's)")
VARIANTS = (
    DEFAULT,
    Variant("h (m = 3)", "h = 4 mm", spacing=4e-3),
    Variant("h (m = 3)", "h = 1 mm", spacing=1e-3),
    Variant("m (eps = 6 mm)", "m = 2 (h = 3 mm)", spacing=3e-3, ratio=2.0, dt_fraction=0.93),
    Variant("m (eps = 6 mm)", "m = 4 (h = 1.5 mm)", spacing=1.5e-3, ratio=4.0, dt_fraction=0.93),
    Variant("dt / limit", "0.25", dt_fraction=0.25),
    Variant("dt / limit", "0.5", dt_fraction=0.5),
    Variant("dt / limit", "0.99", dt_fraction=0.99),
    Variant("precision", "float64", precision="float64"),
    Variant("influence", "constant J = 1", influence="constant", dt_fraction=0.93),
    Variant("influence", "polynomial J = (1 - s^2)^2", influence="polynomial", dt_fraction=0.93),
    Variant("break ratio", "2.5 r_c", break_ratio=2.5),
    Variant("break ratio", "3.5 r_c", break_ratio=3.5),
    Variant("output cadence", "damage every 20 us", damage_every=20e-6, cost_only=True),
    Variant("output cadence", "damage every 100 us", damage_every=100e-6, cost_only=True),
)
REFERENCE = Variant("reference", "h = 1 mm (finest affordable)", spacing=1e-3)
QUICK_VARIANTS = (DEFAULT, VARIANTS[1])
QUICK_REFERENCE = Variant(
    "reference", "h = 2 mm, dt = 0.5 limit, float64", dt_fraction=0.5, precision="float64"
)


def _limit(scene) -> float:
    """The stability limit (s) of a scene's lattice, without building its run."""
    from .._lattice import build_lattice
    from .._stability import stable_time_step

    lattice = build_lattice(scene.body.build(), scene.grid.spacing, scene.grid.horizon)
    return float(stable_time_step(scene._model(2, lattice.spacing.dtype), lattice))


def _run(variant: Variant, force: float, folder: str) -> dict:
    name = f"{variant.knob}_{variant.label}_{force:.3g}".replace(" ", "_").replace("/", "_")
    name = "".join(c for c in name if c.isalnum() or c in "._-")
    toml_path = os.path.join(folder, name + ".toml")
    h5 = os.path.join(folder, name + ".h5")
    with open(toml_path, "w") as f:
        f.write(variant.scene(force).to_toml())
    cost = run_child(_CHILD, (toml_path, h5), what=f"study run {name}")
    return dict(cost=cost, readout=_readout(h5))


def _readout(path: str) -> dict:
    from ..analysis import analyse, read_run

    run = read_run(path)
    result = analyse(run)
    hist = result["history"]
    e = run.energies
    work = float(np.max(np.abs(e["external_work"])))
    return dict(
        branching_time=hist.branching_time,
        branching_point=hist.branching_point,
        mean_speed=result["mean_speed"],
        length=result["final_length"],
        griffith=result["griffith_ratio"],
        residual=float(np.max(np.abs(e["residual"]))) / work if work > 0 else float("nan"),
        tip_t=np.asarray(hist.times),
        tip_x=np.asarray(hist.tip_x[:, 0]),
    )


def _tip_rms(a: dict, ref: dict) -> float:
    """RMS of the leading tip's x against the reference's, over the reference's frames
    before it branches where both have a tip (m)."""
    until = ref["branching_time"] if ref["branching_time"] is not None else np.inf
    t = ref["tip_t"][ref["tip_t"] < until]
    xr = np.interp(t, ref["tip_t"], ref["tip_x"], left=np.nan, right=np.nan)
    xa = np.interp(t, a["tip_t"], a["tip_x"], left=np.nan, right=np.nan)
    ok = np.isfinite(xr) & np.isfinite(xa)
    return float(np.sqrt(np.mean((xa[ok] - xr[ok]) ** 2))) if ok.any() else float("nan")


def _diff(a, b):
    return float("nan") if a is None or b is None else a - b


def accuracy_study(*, quick: bool = False, out_dir: str | None = None, stream=None) -> list[dict]:
    """Run the study; print the table; write accuracy.csv and accuracy.png to out_dir.

    Returns:
        Rows per variant: knob, label, dt_fraction, ms_per_step, wall_s, peak_rss (B),
        wave errors (long-wave c_P, c_S; dispersion at 4 eps and 2 eps, S waves),
        branching time and its error (s), branching-point distance (m), mean tip speed
        error (relative), tip RMS (m), Griffith ratio of 0.2e9, energy residual.
    """
    from ._waves import wave_errors

    def say(line):
        print(line, file=stream or sys.stdout, flush=True)

    variants = QUICK_VARIANTS if quick else VARIANTS
    reference = QUICK_REFERENCE if quick else REFERENCE
    folder = out_dir or tempfile.mkdtemp(prefix="pdfrac_study_")
    os.makedirs(folder, exist_ok=True)
    say(
        f"study accuracy ({'quick' if quick else 'full'}): {len(variants)} variants + reference, "
        f"files in {folder}"
    )
    ref = {f: _run(reference, f, folder)["readout"] for f in (0.3e9, 0.2e9)}
    say(
        f"reference {reference.label}: branching {ref[0.3e9]['branching_time']}, "
        f"Griffith {ref[0.2e9]['griffith']}"
    )
    mu, rho = 27e9, 2440.0  # the plate's target moduli (standard convention)
    rows = []
    for v in variants:
        try:
            r3 = _run(v, 0.3e9, folder)
            r2 = None if v.cost_only else _run(v, 0.2e9, folder)
        except RuntimeError as exc:  # one failed variant does not lose the others
            say(f"{v.knob:16s} {v.label:28s} failed: {str(exc).splitlines()[-1][:200]}")
            continue
        c, o = r3["cost"], r3["readout"]
        setup_scene = v.scene(0.3e9)
        waves = _waves_of(setup_scene, mu, rho, wave_errors)
        bp, bp_ref = o["branching_point"], ref[0.3e9]["branching_point"]
        row = dict(
            knob=v.knob,
            label=v.label,
            dt_fraction=c["dt"] / c["dt_limit"],
            ms_per_step=c["ms_per_step"],
            wall_s=c["wall_s"],
            peak_rss=c["peak_rss"],
            nodes=c["nodes"],
            n_steps=c["n_steps"],
            **waves,
            branching_time=o["branching_time"],
            branching_error=_diff(o["branching_time"], ref[0.3e9]["branching_time"]),
            branching_distance=(
                float(np.hypot(bp[0] - bp_ref[0], bp[1] - bp_ref[1]))
                if bp and bp_ref
                else float("nan")
            ),
            speed_error=(
                o["mean_speed"] / ref[0.3e9]["mean_speed"] - 1
                if o["mean_speed"] and ref[0.3e9]["mean_speed"]
                else float("nan")
            ),
            tip_rms=_tip_rms(o, ref[0.3e9]),
            griffith=None if r2 is None else r2["readout"]["griffith"],
            residual=o["residual"],
            cost_only=v.cost_only,
        )
        rows.append(row)
        say(_line(row))
    for line in convergence_orders(rows, reference=reference):
        say(line)
    if out_dir:
        _write(rows, out_dir)
    return rows


def _order(x, err) -> float:
    """Least-squares slope of log|err| against log x (the convergence order)."""
    x, err = np.asarray(x, float), np.abs(np.asarray(err, float))
    ok = np.isfinite(err) & (err > 0)
    if ok.sum() < 2:
        return float("nan")
    return float(np.polyfit(np.log(x[ok]), np.log(err[ok]), 1)[0])


def convergence_orders(rows, *, reference: Variant = REFERENCE) -> list[str]:
    """Orders where a knob converges: the wave errors in m (at fixed eps: against the
    nonlocal continuum, whatever the reference), and the branching time and tip track
    in h (at fixed m, against `reference`: only where it is finer in h than every
    variant fitted; otherwise a line saying why no order is given)."""
    lines = []
    by_m = [
        (3.0 if r["knob"] == "baseline" else float(r["label"].split()[2]), r)
        for r in rows
        if r["knob"] in ("baseline", "m (eps = 6 mm)")
    ]
    if len(by_m) >= 2:
        m = [x for x, _ in by_m]
        for key in ("c_s_error", "c_p_error", "dispersion_2eps_s"):
            p = _order(m, [r[key] for _, r in by_m])
            lines.append(f"order in m (fixed eps) of {key}: |error| ~ m^{p:.2f} ({len(m)} points)")
    by_h = [
        (2e-3 if r["knob"] == "baseline" else float(r["label"].split()[2]) * 1e-3, r)
        for r in rows
        if r["knob"] in ("baseline", "h (m = 3)")
    ]
    finer = [(h, r) for h, r in by_h if h > 1.5 * reference.spacing]  # not the reference
    if by_h and len(finer) < 2:
        spacings = ", ".join(f"{h * 1e3:g}" for h, _ in sorted(by_h, key=lambda x: x[0]))
        lines.append(
            f"no order in h: the reference ({reference.label}) is not finer in h than the "
            f"variants (h = {spacings} mm); the full study's reference is {REFERENCE.label}"
        )
    elif len(finer) >= 2:
        h = [x for x, _ in finer]
        for key in ("branching_error", "tip_rms"):
            p = _order(h, [r[key] for _, r in finer])
            lines.append(
                f"order in h (fixed m, vs the reference {reference.label}) of {key}: "
                f"|error| ~ h^{p:.2f} ({len(h)} points)"
            )
    return lines


def _waves_of(scene, mu, rho, wave_errors):
    """The variant's wave errors, from its lattice's symbol (float32 unless 64-bit JAX)."""
    import jax.numpy as jnp

    from .._lattice import build_lattice

    dtype = jnp.zeros(()).dtype  # float64 under 64-bit JAX
    lattice = build_lattice(scene.body.build(), scene.grid.spacing, scene.grid.horizon, dtype=dtype)
    model = scene._model(2, dtype)
    return wave_errors(model, lattice, math.sqrt(3 * mu / rho), math.sqrt(mu / rho))


def _fmt(x, scale=1.0, spec=".3g"):
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else format(x * scale, spec)


def _line(r) -> str:
    f = _fmt
    parts = [
        f"{r['knob']:16s} {r['label']:28s} dt {r['dt_fraction']:.2f}",
        f"{r['ms_per_step']:7.2f} ms/step {r['wall_s']:6.1f} s {r['peak_rss'] / 2**30:5.2f} GB |",
        f"c_S {f(r['c_s_error'], 100, '+.1f')}%",
        f"disp(2eps) {f(r['dispersion_2eps_s'], 100, '+.1f')}% |",
        f"branch {f(r['branching_time'], 1e6, '.0f')} us",
        f"({f(r['branching_error'], 1e6, '+.0f')}),",
        f"at {f(r['branching_distance'], 1e3, '.0f')} mm,",
        f"speed {f(r['speed_error'], 100, '+.0f')}%,",
        f"tip rms {f(r['tip_rms'], 1e3, '.1f')} mm |",
        f"Griffith {f(r['griffith'], 1, '.3f')} | residual {f(r['residual'], 1, '.1e')}",
    ]
    return " ".join(parts)


def _write(rows, out_dir):
    import csv

    keys = [k for k in rows[0] if k not in ("cost_only",)]
    with open(os.path.join(out_dir, "accuracy.csv"), "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(keys)
        for r in rows:
            w.writerow(["" if r[k] is None else r[k] for k in keys])
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        return
    plot_accuracy(rows, os.path.join(out_dir, "accuracy.png"))
