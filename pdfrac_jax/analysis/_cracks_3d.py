"""Crack read-outs of 3D runs (host-side NumPy; damage arrays are [nx, ny, nz]).

A crack that grows along +x with its faces normal to y or z is read layer by layer: each
layer across the remaining axis is a 2D section [x, normal], traced by the 2D tools
(`crack_history`). Summed over the layers, the sections' grown lengths times the spacing
give the grown crack area (inclined and branched faces counted by their arc length);
their tips give the crack front, layer by layer, and its speed; a layer whose section
has two tips has branched.
"""

import dataclasses

import numpy as np

from ._cracks import CRACK_THRESHOLD, CrackHistory, crack_history, local_slope

AXIS_NAMES = "xyz"


@dataclasses.dataclass(frozen=True)
class CrackHistory3D:
    """Crack read-outs of a 3D run's saved frames.

    normal_axis: the axis the crack faces are normal to (1 = y or 2 = z); layer_axis:
    the other one, across which the sections are taken, at coordinates `layers` (m);
    sections: the 2D `CrackHistory` of each layer; area: grown crack area per frame (m^2);
    front: the leading tip's x per frame and layer (m, NaN where a layer has no grown
    crack); front_speed: d(mean front)/dt by a least-squares line over `speed_window`
    frames (m/s); branched: layers whose section has branched, per frame;
    branching_time: the first frame from which half the cracked layers have branched
    (None if never).
    """

    times: np.ndarray
    normal_axis: int
    layer_axis: int
    layers: np.ndarray
    sections: list
    area: np.ndarray
    front: np.ndarray
    front_speed: np.ndarray
    branched: np.ndarray
    branching_time: float | None
    speed_window: int


def crack_normal_axis(damage, threshold: float = CRACK_THRESHOLD) -> int:
    """1 (y) or 2 (z): the axis across which the crack is thin. A line of nodes along the
    normal meets a crack face in a node or two, a line in the face plane in many: the
    axis whose lines hold the fewest cracked nodes, on average over the lines that hold
    any, is the normal (1 when nothing is cracked)."""
    cracked = np.asarray(damage) > threshold
    if not cracked.any():
        return 1
    per_line = [cracked.sum(axis=a)[cracked.any(axis=a)].mean() for a in (1, 2)]
    return 1 if per_line[0] <= per_line[1] else 2


def crack_history_3d(
    damage_frames,
    times,
    coordinates,
    *,
    start_x: float,
    normal_axis: int | None = None,
    threshold: float = CRACK_THRESHOLD,
    speed_window: int = 5,
) -> CrackHistory3D:
    """Section every frame across the layer axis and read off area, front and branching.

    damage_frames: [n_frames, nx, ny, nz]; coordinates: (x, y, z) node coordinates (m);
    start_x: where growth is measured from (the notch front); normal_axis: 1 or 2, or
    None to infer it from the last frame (`crack_normal_axis`).
    """
    frames = np.asarray(damage_frames)
    times = np.asarray(times, dtype=np.float64)
    if normal_axis is None:
        normal_axis = crack_normal_axis(frames[-1], threshold)
    if normal_axis not in (1, 2):
        raise ValueError(
            f"normal_axis = {normal_axis!r}: the crack faces are normal to y (1) or z (2)."
        )
    layer_axis = 3 - normal_axis
    x, normal = coordinates[0], coordinates[normal_axis]
    layers = np.asarray(coordinates[layer_axis])
    h = float(layers[1] - layers[0]) if len(layers) > 1 else float(x[1] - x[0])
    sections: list[CrackHistory] = []
    for k in range(len(layers)):
        section = np.take(frames, k, axis=1 + layer_axis)  # [n_frames, nx, n_normal]
        sections.append(
            crack_history(
                section,
                times,
                x,
                normal,
                start_x=start_x,
                threshold=threshold,
                speed_window=speed_window,
            )
        )
    area = h * np.sum([s.length for s in sections], axis=0)
    front = np.stack([_leading(s.tip_x) for s in sections], axis=1)
    grown = np.isfinite(front)
    # Per layer, then averaged: a mean front over the layers that have cracked would jump
    # as more layers join.
    slopes = np.stack([local_slope(times, front[:, k], speed_window) for k in range(len(layers))])
    some = np.isfinite(slopes).any(axis=0)
    front_speed = np.full(len(times), np.nan)
    front_speed[some] = np.nanmean(slopes[:, some], axis=0)
    branched = np.stack([[len(t) >= 2 for t in s.tips] for s in sections], axis=1)
    cracked_layers = np.maximum(grown.sum(axis=1), 1)
    branching = np.flatnonzero(grown.any(axis=1) & (branched.sum(axis=1) >= 0.5 * cracked_layers))
    return CrackHistory3D(
        times=times,
        normal_axis=int(normal_axis),
        layer_axis=int(layer_axis),
        layers=layers,
        sections=sections,
        area=area,
        front=front,
        front_speed=front_speed,
        branched=branched.sum(axis=1),
        branching_time=float(times[branching[0]]) if len(branching) else None,
        speed_window=speed_window,
    )


def _leading(tip_x: np.ndarray) -> np.ndarray:
    """The largest tip x of each frame (NaN for a frame without tips)."""
    tip_x = np.asarray(tip_x, dtype=np.float64)
    out = np.full(len(tip_x), np.nan)
    some = np.isfinite(tip_x).any(axis=1)
    out[some] = np.nanmax(tip_x[some], axis=1)
    return out
