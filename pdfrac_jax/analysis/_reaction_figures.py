"""The reaction forces of a run's prescribed motions: force against time and against the
mean displacement of the held nodes (a tension test's load-displacement curve)."""

import numpy as np


def plot_reactions(run, plt, save) -> None:
    """reactions.png (force-time, one curve per motion and held axis) and
    reaction_displacement.png (force against the held nodes' mean displacement)."""
    if not run.reactions:
        return
    t_us = run.times * 1e6
    fig, ax = plt.subplots(figsize=(7, 4.5))
    fig2, ax2 = plt.subplots(figsize=(7, 4.5))
    for name, r in run.reactions.items():
        for axis in r["components"]:
            c = "xyz".index(axis)
            label = f"{name} ({r['kind']}) {axis}"
            ax.plot(t_us, r["force"][:, c] * 1e-3, label=label)
            ax2.plot(
                r["displacement"][:, c] * 1e3, r["force"][:, c] * 1e-3, ".-", ms=3, label=label
            )
    ax.axhline(0.0, color="gray", lw=0.6)
    ax.set(
        xlabel="t (us)",
        ylabel="reaction force (kN per m of thickness)",
        title="force each prescribed motion or impactor exerts on the body",
    )
    ax2.set(
        xlabel="mean displacement of the held nodes (mm)",
        ylabel="reaction force (kN per m of thickness)",
        title="reaction force against displacement",
    )
    for a in (ax, ax2):
        a.legend(fontsize=8)
        a.grid(alpha=0.3)
    save(fig, "reactions.png")
    save(fig2, "reaction_displacement.png")


def reaction_lines(run) -> list[str]:
    """One summary line per motion: its largest reaction force and final displacement."""
    lines = []
    for name, r in run.reactions.items():
        for axis in r["components"]:
            c = "xyz".index(axis)
            force = r["force"][:, c]
            peak = int(np.argmax(np.abs(force))) if len(force) else 0
            lines.append(
                f"reaction {name} ({r['kind']}) {axis}: peak {force[peak]:.4g} N/m at "
                f"{run.times[peak] * 1e6:.1f} us; final displacement "
                f"{r['displacement'][-1, c]:.4g} m"
            )
    return lines
