"""Figures and crack read-outs of a 3D run: damage slices on any plane, the crack surface
seen along its normal (coloured by when each part cracked), the front and the area
against time, the energies and the reactions."""

import numpy as np

from .._runfile import RunData
from ..scene import Scene
from ._cracks import CRACK_THRESHOLD
from ._cracks_3d import AXIS_NAMES, crack_history_3d
from ._waves import rayleigh_speed


def parse_slice(text: str) -> tuple[int, float]:
    """'z=0.01' -> (2, 0.01): a plane normal to that axis at that coordinate (m)."""
    axis, _, position = text.partition("=")
    axis = axis.strip().lower()
    try:
        value = float(position)
    except ValueError:
        value = None
    if axis not in AXIS_NAMES or value is None or not np.isfinite(value):
        raise ValueError(
            f"--slice {text!r}: give an axis and a coordinate in m, e.g. z=0.01 (the plane "
            "z = 10 mm)."
        )
    return AXIS_NAMES.index(axis), value


def analyse_3d(run: RunData, speed_window: int = 5) -> dict:
    """Crack area, front and branching (`crack_history_3d`), the Griffith ratio
    F / (Gc A) and the Rayleigh speed of the scene's material (nu = 1/4)."""
    scene = Scene.from_toml(run.scene_toml)
    coordinates = (run.x, run.y, run.z)
    notch = [c.build().extreme_points()[:, 0].max() for c in scene.precrack]
    start_x = max(notch, default=float(run.x[0]))
    hist = crack_history_3d(
        run.fields["damage"],
        run.field_times["damage"],
        coordinates,
        start_x=start_x,
        speed_window=speed_window,
    )
    material = scene.material
    mu = material.shear(3)
    c_s = np.sqrt(mu / material.density)
    griffith = None
    if hist.area[-1] > 0 and "failure" in run.energies:
        griffith = float(run.energies["failure"][-1] / (material.fracture_energy * hist.area[-1]))
    speeds = hist.front_speed[np.isfinite(hist.front_speed) & (hist.front_speed > 0)]
    return dict(
        history=hist,
        start_x=start_x,
        rayleigh_speed=rayleigh_speed(np.sqrt(3.0) * c_s, c_s),
        griffith_ratio=griffith,
        mean_speed=float(speeds.mean()) if speeds.size else None,
        max_speed=float(speeds.max()) if speeds.size else None,
    )


def summary_lines_3d(result: dict) -> list[str]:
    hist = result["history"]
    normal = AXIS_NAMES[hist.normal_axis]
    lines = [f"crack faces normal to {normal}; sections across {AXIS_NAMES[hist.layer_axis]}"]
    lines.append(
        f"grown crack area: {hist.area[-1] * 1e6:.1f} mm^2 beyond x = {result['start_x']:.4g} m"
    )
    front = hist.front[-1]
    if np.isfinite(front).any():
        lines.append(
            f"crack front at {hist.times[-1] * 1e6:.0f} us: x = {np.nanmin(front):.4f}.."
            f"{np.nanmax(front):.4f} m over {int(np.isfinite(front).sum())} of "
            f"{len(front)} layers"
        )
    c_r = result["rayleigh_speed"]
    if result["mean_speed"] is not None:
        lines.append(
            f"front speed: mean {result['mean_speed']:.0f} m/s ({result['mean_speed'] / c_r:.2f}"
            f" c_R), max {result['max_speed']:.0f} m/s; c_R = {c_r:.0f} m/s"
        )
    if hist.branching_time is not None:
        lines.append(f"branching: t = {hist.branching_time * 1e6:.0f} us (half the layers)")
    else:
        lines.append("branching: none")
    if result["griffith_ratio"] is not None:
        lines.append(f"Griffith ratio F / (Gc A): {result['griffith_ratio']:.3f}")
    return lines


def draw_3d(run: RunData, result: dict, plt, save, slices=()) -> None:
    """The 3D figures, each handed to save(fig, name)."""
    coordinates = (run.x, run.y, run.z)
    damage = run.fields["damage"][-1]
    t_last = run.field_times["damage"][-1]
    planes = list(slices) or [(a, float(np.median(coordinates[a]))) for a in (2, 1, 0)]
    for axis, position in planes:
        index = int(np.argmin(np.abs(coordinates[axis] - position)))
        shown = [a for a in range(3) if a != axis]
        section = np.take(damage, index, axis=axis)  # [first shown, second shown]
        a, b = (coordinates[k] for k in shown)
        fig, ax = plt.subplots(figsize=(8, 4.4))
        im = ax.imshow(
            section.T, origin="lower", extent=[a[0], a[-1], b[0], b[-1]], cmap="Greys",
            vmin=0, vmax=1,
        )  # fmt: skip
        fig.colorbar(im, ax=ax, label="damage")
        name = AXIS_NAMES[axis]
        at = coordinates[axis][index]
        ax.set(
            xlabel=f"{AXIS_NAMES[shown[0]]} (m)",
            ylabel=f"{AXIS_NAMES[shown[1]]} (m)",
            aspect="equal",
            title=f"damage on the plane {name} = {at * 1e3:.1f} mm at {t_last * 1e6:.0f} us",
        )
        save(fig, f"damage_{name}_{at * 1e3:.1f}mm.png")

    hist = result["history"]
    # When each column (along the crack normal) first held a cracked node.
    cracked = run.fields["damage"] > CRACK_THRESHOLD
    column = cracked.any(axis=1 + hist.normal_axis)  # [frame, x, layer]
    first = np.where(column.any(axis=0), np.argmax(column, axis=0), -1)
    times = np.asarray(run.field_times["damage"]) * 1e6
    when = np.where(first >= 0, times[np.maximum(first, 0)], np.nan)
    layers = hist.layers
    fig, ax = plt.subplots(figsize=(8, 3.6))
    im = ax.imshow(
        when.T, origin="lower", extent=[run.x[0], run.x[-1], layers[0], layers[-1]],
        cmap="viridis", aspect="auto",
    )  # fmt: skip
    fig.colorbar(im, ax=ax, label="time cracked (us)")
    ax.set(
        xlabel="x (m)",
        ylabel=f"{AXIS_NAMES[hist.layer_axis]} (m)",
        title=f"crack surface seen along {AXIS_NAMES[hist.normal_axis]} (damage > "
        f"{CRACK_THRESHOLD})",
    )
    save(fig, "crack_surface.png")

    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7, 7), sharex=True)
    for k in range(hist.front.shape[1]):
        a1.plot(hist.times * 1e6, hist.front[:, k], lw=0.8)
    a1.set(ylabel="front x per layer (m)", title="crack front and grown area")
    a2.plot(hist.times * 1e6, hist.area * 1e6, ".-")
    a2.set(xlabel="t (us)", ylabel="grown crack area (mm^2)")
    save(fig, "crack_front.png")
