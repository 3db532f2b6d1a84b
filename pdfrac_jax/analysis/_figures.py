"""The seed's section-9 figures and crack read-outs from a run's HDF5 file (needs matplotlib).

`write_figures(run.h5, out_dir)` writes PNGs: crack path (last frame), u_y at 450 and
700 us, contour lines of W and of Z (0 <= Z <= 1) around the tip(s) at two times
(450/700 us for a straight crack, 500/600 us when the crack branches, as in the seed),
energies versus time, and tip position and speed versus time; it returns a summary
(branching, tip speeds, W-peak distances, Griffith ratio) that `pdfrac figures` prints.
"""

import os

import numpy as np

from .._errors import RunFileError
from .._fields import FIELDS
from .._runfile import RunData, read_run
from ..scene import Scene
from ._cracks import (
    CrackHistory,
    crack_history,
    crack_length,
    energy_density_peak,
    griffith_ratio,
)
from ._figures_3d import analyse_3d, draw_3d, summary_lines_3d
from ._quasi_static_figures import write_quasi_static_figures
from ._reaction_figures import plot_reactions, reaction_lines
from ._waves import rayleigh_speed


def _nearest(times, t):
    return int(np.argmin(np.abs(np.asarray(times) - t)))


def analyse(run: RunData, speed_window: int = 5) -> dict:
    """Crack history, W peaks at the W frames, Griffith ratio, wave speeds of the scene."""
    scene = Scene.from_toml(run.scene_toml)
    notch_tip = max(
        (max((c.start, c.end), key=lambda q: q[0]) for c in scene.precrack),
        default=(run.x[0], run.y[len(run.y) // 2]),
        key=lambda q: q[0],
    )
    notch_end = notch_tip[0]
    hist = crack_history(
        run.fields["damage"],
        run.field_times["damage"],
        run.x,
        run.y,
        start_x=notch_end,
        speed_window=speed_window,
    )
    peaks = []
    if "W" in run.fields:
        for t, W in zip(run.field_times["W"], run.fields["W"], strict=True):
            if not np.max(W) > 0:  # unloaded frame: no peak to speak of
                continue
            i = _nearest(hist.times, t)
            # Before the crack grows, the notch tip is the tip.
            grown = bool(len(hist.tips[i]))
            tips = hist.tips[i] if grown else np.asarray([notch_tip], dtype=float)
            point, dist, ahead = energy_density_peak(W, run.fields["damage"][i], run.x, run.y, tips)
            peaks.append(
                dict(
                    time=float(t),
                    tips=tips.tolist(),
                    peak=point,
                    distance=dist,
                    ahead=ahead,
                    grown=grown,
                )
            )
    material = scene.material
    mu = material.shear(2)
    rho = material.density
    c_s, c_p = np.sqrt(mu / rho), np.sqrt(3 * mu / rho)  # bond-based 2D: lambda = mu
    c_r = rayleigh_speed(c_p, c_s)
    length = crack_length(hist.paths[-1], notch_end)
    griffith = None
    if length > 0 and "failure" in run.energies:
        griffith = griffith_ratio(run.energies["failure"][-1], material.fracture_energy, length)
    growing = np.isfinite(hist.tip_speed[:, 0]) & (hist.tip_speed[:, 0] > 0)
    return dict(
        history=hist,
        peaks=peaks,
        rayleigh_speed=c_r,
        notch_end=notch_end,
        notch_tip=tuple(float(c) for c in notch_tip),
        final_length=length,
        griffith_ratio=griffith,
        mean_speed=float(np.nanmean(hist.tip_speed[growing])) if growing.any() else None,
        max_speed=float(np.nanmax(hist.tip_speed)) if growing.any() else None,
    )


def _figure_times(result) -> tuple[float, float]:
    return (500e-6, 600e-6) if result["history"].branching_time is not None else (450e-6, 700e-6)


def write_figures(
    path: str, out_dir: str, *, contour_times=None, slices=(), dpi: int = 110
) -> dict:
    """Write the PNGs into out_dir and return the analysis summary (see `analyse`).

    A 3D run gets damage slices instead of the plate's maps: on the planes `slices`
    ((axis 0/1/2, coordinate in m) pairs; default the mid-planes of z, y and x), the
    crack surface along its normal, the front and the area (see `analyse_3d`).

    A requested time outside the run's frames (more than half a frame spacing beyond its
    first or last frame) is skipped, and times that fall on the same frame give one
    figure: result["written"] lists the files, result["skipped"] what was left out and why.
    """
    try:
        import matplotlib
    except ImportError:
        raise RunFileError(
            "pdfrac figures needs matplotlib: pip install 'pdfrac_jax[figures]' "
            "(or pip install matplotlib)."
        ) from None

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    run = read_run(path)
    if run.scheme == "quasi_static":
        return _quasi_static(run, out_dir, plt, dpi)
    if not len(run.fields.get("damage", ())):
        raise RunFileError(
            f"{path!r} holds no damage frames, from which pdfrac figures draws the crack: "
            'run the scene with "damage" in output.fields (its reactions and energies are '
            "in the file for pdfrac_jax.read_run)."
        )
    os.makedirs(out_dir, exist_ok=True)
    written, skipped = [], []

    def save(fig, name):
        fig.savefig(os.path.join(out_dir, name), dpi=dpi, bbox_inches="tight")
        plt.close(fig)
        written.append(name)

    if run.z is not None:
        result = analyse_3d(run)
        draw_3d(run, result, plt, save, slices)
        _energy_figure(run, plt, save, "energy (J)")
        plot_reactions(run, plt, save)
        result.update(reaction_lines=reaction_lines(run), written=written, skipped=skipped)
        return result
    result = analyse(run)
    hist = result["history"]
    extent = [run.x[0], run.x[-1], run.y[0], run.y[-1]]

    def frames_at(times, field):
        """Frame indices of `field` for the requested times: in range, each once."""
        ft = np.asarray(run.field_times[field])
        spacing = np.median(np.diff(ft)) if len(ft) > 1 else 0.0
        chosen = []
        for t in times:
            i = _nearest(ft, t)
            if abs(ft[i] - t) > 0.5 * spacing + 1e-12:
                skipped.append(
                    f"{field} at {t * 1e6:.0f} us: the run's {field} frames span "
                    f"{ft[0] * 1e6:.0f}..{ft[-1] * 1e6:.0f} us"
                )
            elif i not in chosen:
                chosen.append(i)
        return chosen

    # Crack path at the last damage frame.
    fig, ax = plt.subplots(figsize=(8, 4.4))
    ax.imshow(
        run.fields["damage"][-1].T, origin="lower", extent=extent, cmap="Greys", vmin=0, vmax=1
    )
    for p in hist.paths[-1]:
        ax.plot(p.points[:, 0], p.points[:, 1], "r-", lw=1.2)
    ax.set(
        xlabel="x (m)",
        ylabel="y (m)",
        title=f"crack path at {hist.times[-1] * 1e6:.0f} us (damage, traced path in red)",
    )
    save(fig, "crack_path.png")

    if "u" in run.fields:
        for i in frames_at((450e-6, 700e-6), "u"):
            fig, ax = plt.subplots(figsize=(8, 4.4))
            im = ax.imshow(
                run.fields["u"][i, 1].T * 1e3, origin="lower", extent=extent, cmap="RdBu_r"
            )
            fig.colorbar(im, ax=ax, label="u_y (mm)")
            ax.set(
                xlabel="x (m)",
                ylabel="y (m)",
                title=f"u_y at {run.field_times['u'][i] * 1e6:.0f} us",
            )
            save(fig, f"uy_{run.field_times['u'][i] * 1e6:.0f}us.png")

    for name in ("W", "Z"):
        if name not in run.fields:
            continue
        for i in frames_at(contour_times or _figure_times(result), name):
            tf = run.field_times[name][i]
            tips = hist.tips[_nearest(hist.times, tf)]
            centre = tips.mean(axis=0) if len(tips) else np.asarray(result["notch_tip"])
            half = 0.06 + (np.ptp(tips[:, 1]) / 2 if len(tips) > 1 else 0)
            xs = (run.x > centre[0] - half) & (run.x < centre[0] + half)
            ys = (run.y > centre[1] - half) & (run.y < centre[1] + half)
            field = run.fields[name][i][np.ix_(xs, ys)].T
            damage = run.fields["damage"][_nearest(hist.times, tf)][np.ix_(xs, ys)].T
            fig, ax = plt.subplots(figsize=(6, 5.5))
            ax.imshow(
                damage,
                origin="lower",
                cmap="Greys",
                vmin=0,
                vmax=1,
                extent=[run.x[xs][0], run.x[xs][-1], run.y[ys][0], run.y[ys][-1]],
            )
            if name == "Z":
                levels = np.linspace(0.0, 1.0, 11)
                field = np.where(damage > 0.3, np.nan, field)
            else:
                intact = np.where(damage < 1e-6, field, np.nan)
                top = np.nanmax(intact) if np.isfinite(intact).any() else 1.0
                # W spans decades near a tip: linear levels from 5% of the peak left
                # only the lowest level visible; log-spaced levels from the 90th
                # percentile (below it, the wave noise of the whole plate) show the tip.
                low = np.nanpercentile(intact, 90) if np.isfinite(intact).any() else 0.01 * top
                levels = np.geomspace(max(low, 1e-3 * top), top, 10)
                norm = matplotlib.colors.LogNorm(levels[0], levels[-1])
            cs = ax.contour(
                run.x[xs],
                run.y[ys],
                field,
                levels=levels,
                cmap="viridis",
                norm=norm if name == "W" else None,
            )
            bar = fig.colorbar(
                cs, ax=ax, label=f"{name}: {FIELDS[name].description} ({FIELDS[name].units})"
            )
            bar.set_ticks(levels, labels=[f"{v:.3g}" for v in levels])
            if len(tips):
                ax.plot(tips[:, 0], tips[:, 1], "r^", ms=8, label="tip")
            if name == "W":
                peak = next((p for p in result["peaks"] if p["time"] == tf), None)
                if peak:
                    ax.plot(*peak["peak"], "k*", ms=12, label="max W (intact)")
            if ax.get_legend_handles_labels()[0]:
                ax.legend(loc="lower left", fontsize=8)
            ax.set(
                xlabel="x (m)",
                ylabel="y (m)",
                aspect="equal",
                title=f"{name} contours at {tf * 1e6:.0f} us",
            )
            save(fig, f"{name}_contours_{tf * 1e6:.0f}us.png")

    _energy_figure(run, plt, save, "energy per unit thickness (J/m)")

    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7, 7), sharex=True)
    for k in range(hist.tip_x.shape[1]):
        a1.plot(hist.times * 1e6, hist.tip_x[:, k], ".-", ms=3, label=f"tip {k} x")
        a1.plot(hist.times * 1e6, hist.tip_y[:, k], ":", label=f"tip {k} y")
        a2.plot(hist.times * 1e6, hist.tip_speed[:, k], ".-", ms=3, label=f"tip {k}")
    if hist.branching_time is not None:
        for a in (a1, a2):
            a.axvline(hist.branching_time * 1e6, color="k", lw=0.8, ls="--")
    c_r = result["rayleigh_speed"]
    a2.axhline(c_r, color="gray", lw=0.8)
    a2.text(hist.times[0] * 1e6, c_r, f" c_R = {c_r:.0f} m/s", va="bottom", fontsize=8)
    a1.set(ylabel="tip position (m)", title="crack tips")
    a2.set(xlabel="t (us)", ylabel=f"tip speed (m/s), {hist.speed_window}-frame fit")
    a1.legend(fontsize=7)
    a2.legend(fontsize=7)
    save(fig, "tips.png")
    plot_reactions(run, plt, save)
    result["reaction_lines"] = reaction_lines(run)
    result["written"] = written
    result["skipped"] = skipped
    return result


def _energy_figure(run, plt, save, ylabel: str) -> None:
    e = run.energies
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for k, label in [
        ("kinetic", "K"),
        ("elastic", "E"),
        ("damage", "D"),
        ("external_work", "W_ext"),
        ("residual", "residual"),
        ("failure", "F (seed)"),
    ]:
        ax.plot(run.times * 1e6, e[k], label=label)
    ax.set(xlabel="t (us)", ylabel=ylabel, title="energies")
    ax.legend()
    save(fig, "energies.png")


def _quasi_static(run, out_dir, plt, dpi) -> dict:
    os.makedirs(out_dir, exist_ok=True)
    written = []

    def save(fig, name):
        fig.savefig(os.path.join(out_dir, name), dpi=dpi, bbox_inches="tight")
        plt.close(fig)
        written.append(name)

    lines = write_quasi_static_figures(run, plt, save)
    return dict(lines=lines, written=written, skipped=[])


def summary_lines(result: dict) -> list[str]:
    if "lines" in result:  # a quasi-static run's
        return list(result["lines"])
    if not isinstance(result["history"], CrackHistory):  # a 3D run's
        return summary_lines_3d(result) + result.get("reaction_lines", [])
    hist = result["history"]
    c_r = result["rayleigh_speed"]
    lines = []
    if hist.branching_time is not None:
        bx, by = hist.branching_point or (float("nan"), float("nan"))
        lines.append(f"branching: t = {hist.branching_time * 1e6:.0f} us at ({bx:.3f}, {by:.3f}) m")
    else:
        lines.append("branching: none")
    if result["mean_speed"] is not None:
        lines.append(
            f"tip speed: mean {result['mean_speed']:.0f} m/s "
            f"({result['mean_speed'] / c_r:.2f} c_R), max {result['max_speed']:.0f} m/s "
            f"({result['max_speed'] / c_r:.2f} c_R); c_R = {c_r:.0f} m/s"
        )
    lines.append(f"grown crack length: {result['final_length']:.3f} m")
    if result["griffith_ratio"] is not None:
        lines.append(f"Griffith ratio F / (Gc L): {result['griffith_ratio']:.3f}")
    for p in result["peaks"]:
        tip = "tip" if p["grown"] else "notch tip (no growth yet)"
        lines.append(
            f"W peak at {p['time'] * 1e6:4.0f} us: ({p['peak'][0]:.3f}, {p['peak'][1]:.3f}) m, "
            f"{p['distance'] * 1e3:.1f} mm from the nearest {tip}, "
            f"{'ahead of' if p['ahead'] else 'behind'} it"
        )
    return lines + result.get("reaction_lines", [])
