"""Figures of a quasi-static run file: the load-displacement curve per grip, the energies
per load time, the damage at the peak and at the last load time."""

import numpy as np


def _curves(run):
    """(label, displacement [n] (m), force [n] (N/m)) per grip and held axis that moves
    and carries load (above 1e-6 of the largest force; where no grip moves, every one
    that carries load)."""
    out = []
    for name, r in run.reactions.items():
        for axis in r["components"]:
            c = "xyz".index(axis)
            out.append((f"{name} {axis}", r["displacement"][:, c], r["force"][:, c]))
    largest = max((np.max(np.abs(f), initial=0.0) for _, _, f in out), default=0.0)
    loaded = [x for x in out if np.max(np.abs(x[2]), initial=0.0) > 1e-6 * largest]
    moving = [x for x in loaded if np.ptp(x[1]) > 0]
    return moving or loaded


def write_quasi_static_figures(run, plt, save) -> list[str]:
    """load_displacement.png, energies.png and damage maps; returns the summary lines."""
    unstable = np.asarray(run.quasi_static.get("unstable", np.zeros(len(run.times), bool)))
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for label, shift, force in _curves(run):
        ax.plot(shift * 1e6, force * 1e-3, ".-", ms=4, label=label)
        if unstable.any():
            ax.plot(shift[unstable] * 1e6, force[unstable] * 1e-3, "rx", ms=8)
    if unstable.any():
        ax.plot([], [], "rx", label="unstable load step (crack ran between load steps)")
    ax.axhline(0.0, color="gray", lw=0.6)
    ax.set(
        xlabel="mean displacement of the grip's nodes (um)",
        ylabel="reaction force (kN per m of thickness)",
        title="load-displacement curve (each point an equilibrium)",
    )
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    save(fig, "load_displacement.png")

    e = run.energies
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for key, label in [
        ("elastic", "E"),
        ("damage", "D (released by breaking)"),
        ("external_work", "W_ext (trapezoid)"),
        ("residual", "E + D - W_ext"),
    ]:
        ax.plot(run.times, e[key], ".-", ms=3, label=label)
    ax.set(xlabel="load time (s)", ylabel="energy per unit thickness (J/m)", title="energies")
    ax.legend(fontsize=8)
    save(fig, "energies.png")

    if len(run.fields.get("damage", ())):
        extent = [run.x[0], run.x[-1], run.y[0], run.y[-1]]
        curves = _curves(run)
        peak = int(np.argmax(np.abs(curves[0][2]))) if curves else len(run.times) - 1
        for i, what in ((peak, "peak"), (len(run.times) - 1, "last")):
            aspect = (extent[3] - extent[2]) / (extent[1] - extent[0])
            fig, ax = plt.subplots(figsize=(8, 1.2 + 8 * aspect))
            damage = run.fields["damage"][i].T
            ax.imshow(damage, origin="lower", extent=extent, cmap="Greys", vmin=0, vmax=1)
            ax.set(
                xlabel="x (m)",
                ylabel="y (m)",
                title=f"damage at the {what} load time, t = {run.times[i]:.4g} s",
            )
            save(fig, f"damage_{what}.png")
    return quasi_static_lines(run)


def quasi_static_lines(run) -> list[str]:
    """One line per grip and axis (its peak force and where), the unstable load times,
    the solver's totals and the energy residual before the first break."""
    lines = []
    for label, shift, force in _curves(run):
        k = int(np.argmax(np.abs(force)))
        lines.append(
            f"reaction {label}: peak {force[k]:.4g} N/m at {shift[k]:.4g} m "
            f"(load time {run.times[k]:.4g} s)"
        )
    record = run.quasi_static
    if record:
        unstable = run.times[np.asarray(record["unstable"], bool)]
        lines.append(
            f"load times: {len(run.times)}; Newton steps {int(np.sum(record['newton_steps']))}; "
            f"bonds broken {int(np.sum(record['broken']))}; unstable at t = "
            f"{[float(f'{t:.4g}') for t in unstable] or 'none'} s"
        )
        intact = np.cumsum(record["broken"]) == 0
        if intact.any():
            last = int(np.flatnonzero(intact)[-1])
            work = run.energies["external_work"][last]
            residual = run.energies["residual"][last]
            lines.append(
                f"energy residual before the first break: {residual:.3g} J/m "
                f"({residual / work if work else 0.0:.2g} of the work)"
            )
    return lines
