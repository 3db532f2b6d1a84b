"""Crack read-outs on saved node-damage fields (host-side NumPy; damage arrays are [nx, ny]).

The crack set is the set of nodes whose damage exceeds a threshold. Paths are traced
column by column (x increasing): each vertical run of cracked nodes in a column gives one
path point (its mid-height), and runs are linked to the path that ended nearest to them
within `link` metres. A path that two runs continue splits there: that is a branch point.
This suits cracks that keep moving in +x (the seed's plates); a crack that turns back
in x is cut into several paths.
"""

import dataclasses

import numpy as np

CRACK_THRESHOLD = 0.3
"""Damage above which a node counts as cracked. A node beside a straight crack on the
paper's lattice (m = 3) loses about 0.45 of its bond weight, one at a cut notch end less:
0.3 keeps both and leaves out nodes that lost a few bonds."""


def crack_branches_at(damage, y, column: int, threshold: float = CRACK_THRESHOLD):
    """The y-extents (m) of the separate cracked runs crossing grid column `column`."""
    cracked = np.asarray(damage)[column] > threshold
    edges = np.flatnonzero(np.diff(np.concatenate([[0], cracked.astype(int), [0]])))
    return [(float(y[a]), float(y[b - 1])) for a, b in zip(edges[::2], edges[1::2], strict=True)]


@dataclasses.dataclass(frozen=True)
class CrackPath:
    """A polyline (points [n, 2] in m) with the index of the path it branched from (-1: root)."""

    points: np.ndarray
    parent: int = -1

    @property
    def length(self) -> float:
        return float(np.sum(np.linalg.norm(np.diff(self.points, axis=0), axis=1)))


def _polyline_length_beyond(points: np.ndarray, x0: float) -> float:
    """Length of the part of a polyline with x >= x0 (segments clipped at x0)."""
    total = 0.0
    for p, q in zip(points[:-1], points[1:], strict=True):
        lo, hi = (p, q) if p[0] <= q[0] else (q, p)
        if hi[0] <= x0:
            continue
        if lo[0] < x0:
            lo = lo + (hi - lo) * (x0 - lo[0]) / (hi[0] - lo[0])
        total += float(np.linalg.norm(hi - lo))
    return total


def trace_crack_paths(
    damage,
    x,
    y,
    *,
    threshold: float = CRACK_THRESHOLD,
    link: float | None = None,
    gap_columns: int = 2,
    min_length: float | None = None,
) -> list[CrackPath]:
    """Crack paths of one damage field as a tree of polylines (see the module notes).

    link: largest jump (m) in y between consecutive points of a path (default 6 h);
    gap_columns: columns a path may skip; min_length: leaves shorter than this (default
    3 h) are dropped as noise.
    """
    damage = np.asarray(damage)
    x, y = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
    h = float(x[1] - x[0])
    link = 6 * h if link is None else link
    min_length = 3 * h if min_length is None else min_length
    paths: list[dict] = []  # points, parent, last column, open
    for c in range(damage.shape[0]):
        runs = crack_branches_at(damage, y, c, threshold)
        mids = [0.5 * (a + b) for a, b in runs]
        open_paths = [i for i, p in enumerate(paths) if p["open"] and c - p["col"] <= gap_columns]
        claims: dict[int, list[float]] = {}
        for ym in mids:
            best = min(open_paths, key=lambda i: abs(paths[i]["points"][-1][1] - ym), default=None)
            if best is not None and abs(paths[best]["points"][-1][1] - ym) <= link:
                claims.setdefault(best, []).append(ym)
            else:
                paths.append(dict(points=[(x[c], ym)], parent=-1, col=c, open=True))
        for i, ys in claims.items():
            if len(ys) == 1:
                paths[i]["points"].append((x[c], ys[0]))
                paths[i]["col"] = c
            else:  # the path splits: close it, start a child from its last point per run
                paths[i]["open"] = False
                start = paths[i]["points"][-1]
                for ym in ys:
                    paths.append(dict(points=[start, (x[c], ym)], parent=i, col=c, open=True))
        for i in open_paths:
            if c - paths[i]["col"] > gap_columns:
                paths[i]["open"] = False
    return _prune([CrackPath(np.asarray(p["points"]), p["parent"]) for p in paths], min_length)


def _prune(paths: list[CrackPath], min_length: float) -> list[CrackPath]:
    """Drop short leaves (noise) and merge a parent with its only remaining child."""
    while True:
        children = {i: [j for j, p in enumerate(paths) if p.parent == i] for i in range(len(paths))}
        drop = next(
            (i for i, p in enumerate(paths) if not children[i] and p.length < min_length), None
        )
        merge = (
            next((i for i in range(len(paths)) if len(children[i]) == 1), None)
            if drop is None
            else None
        )
        if drop is None and merge is None:
            return paths
        if drop is not None:
            keep = [j for j in range(len(paths)) if j != drop]
        else:
            child = children[merge][0]
            joined = np.concatenate([paths[merge].points, paths[child].points[1:]])
            paths = list(paths)
            paths[merge] = CrackPath(joined, paths[merge].parent)
            for j, p in enumerate(paths):
                if p.parent == child:
                    paths[j] = CrackPath(p.points, merge)
            keep = [j for j in range(len(paths)) if j != child]
        index = {old: new for new, old in enumerate(keep)}
        paths = [CrackPath(paths[j].points, index.get(paths[j].parent, -1)) for j in keep]


def crack_tips(paths: list[CrackPath]) -> np.ndarray:
    """The end points [k, 2] (m) of the leaf paths, sorted by y."""
    parents = {p.parent for p in paths}
    tips = [p.points[-1] for i, p in enumerate(paths) if i not in parents]
    return np.asarray(sorted(tips, key=lambda q: q[1])).reshape(-1, 2)


def crack_length(paths: list[CrackPath], start_x: float = -np.inf) -> float:
    """Total length (m) of the crack paths where x >= start_x (e.g. beyond a notch tip)."""
    return sum(_polyline_length_beyond(p.points, start_x) for p in paths)


def _arclength_to_tips(paths: list[CrackPath], start_x: float) -> dict[int, float]:
    """For each leaf path, the length from start_x along its ancestry to its tip."""
    parents = {p.parent for p in paths}
    out = {}
    for i in range(len(paths)):
        if i in parents:
            continue
        total, j = 0.0, i
        while j >= 0:
            total += _polyline_length_beyond(paths[j].points, start_x)
            j = paths[j].parent
        out[i] = total
    return out


def local_slope(t: np.ndarray, s: np.ndarray, window: int) -> np.ndarray:
    """ds/dt by least-squares lines over `window` points centred on each sample (NaN-aware)."""
    out = np.full(len(t), np.nan)
    half = window // 2
    for i in range(len(t)):
        lo, hi = max(0, i - half), min(len(t), i + half + 1)
        ok = np.isfinite(s[lo:hi])
        if ok.sum() >= 2:
            out[i] = np.polyfit(t[lo:hi][ok], s[lo:hi][ok], 1)[0]
    return out


@dataclasses.dataclass(frozen=True)
class CrackHistory:
    """Crack read-outs over saved frames.

    tips[i]: tip positions [k, 2] at times[i] (sorted by y); tip_x, tip_y, tip_arclength:
    [n_frames, max_tips] padded with NaN, tips labelled by y order; tip_speed: d(arclength)/dt
    by a least-squares line over `speed_window` frames, per tip label (m/s); length: grown
    crack length beyond start_x; branching_time / branching_point: the first frame from
    which two or more tips persist, and the split point of the paths (None if none).
    """

    times: np.ndarray
    paths: list
    tips: list
    tip_x: np.ndarray
    tip_y: np.ndarray
    tip_arclength: np.ndarray
    tip_speed: np.ndarray
    length: np.ndarray
    branching_time: float | None
    branching_point: tuple[float, float] | None
    speed_window: int


def crack_history(
    damage_frames,
    times,
    x,
    y,
    *,
    start_x: float,
    threshold: float = CRACK_THRESHOLD,
    speed_window: int = 5,
    persist: int = 2,
    **trace_options,
) -> CrackHistory:
    """Trace every frame and read off tips, their speeds, the crack length and branching.

    start_x: where growth is measured from (the notch tip). A branching counts once two
    or more tips beyond start_x persist for `persist` consecutive frames.
    """
    times = np.asarray(times, dtype=np.float64)
    all_paths, tips, arcs = [], [], []
    for d in damage_frames:
        paths = trace_crack_paths(d, x, y, threshold=threshold, **trace_options)
        paths = [p for p in paths if p.points[:, 0].max() > start_x]
        all_paths.append(paths)
        arclength = _arclength_to_tips(paths, start_x)
        leaf = sorted(arclength, key=lambda i: paths[i].points[-1][1])
        leaf = [i for i in leaf if paths[i].points[-1][0] > start_x]
        tips.append(np.asarray([paths[i].points[-1] for i in leaf]).reshape(-1, 2))
        arcs.append([arclength[i] for i in leaf])
    width = max((len(t) for t in tips), default=0) or 1
    tip_x = np.full((len(times), width), np.nan)
    tip_y = np.full_like(tip_x, np.nan)
    tip_s = np.full_like(tip_x, np.nan)
    for i, (tp, ss) in enumerate(zip(tips, arcs, strict=True)):
        tip_x[i, : len(tp)] = tp[:, 0]
        tip_y[i, : len(tp)] = tp[:, 1]
        tip_s[i, : len(ss)] = ss
    # Before branching, the one tip is label 0; spread it to every label so speeds are continuous.
    counts = np.asarray([len(t) for t in tips])
    branching_time = branching_point = None
    for i in range(len(times) - persist + 1):
        if np.all(counts[i : i + persist] >= 2):
            branching_time = float(times[i])
            paths = all_paths[i]
            splits = [p.points[0] for p in paths if p.parent >= 0]
            if splits:
                first = min(splits, key=lambda q: q[0])
                branching_point = (float(first[0]), float(first[1]))
            break
    if branching_time is not None:
        before = times < branching_time
        for k in range(1, width):
            tip_s[before, k] = tip_s[before, 0]
    speed = np.stack([local_slope(times, tip_s[:, k], speed_window) for k in range(width)], 1)
    length = np.asarray([crack_length(p, start_x) for p in all_paths])
    return CrackHistory(
        times=times,
        paths=all_paths,
        tips=tips,
        tip_x=tip_x,
        tip_y=tip_y,
        tip_arclength=tip_s,
        tip_speed=speed,
        length=length,
        branching_time=branching_time,
        branching_point=branching_point,
        speed_window=speed_window,
    )


def griffith_ratio(failure_energy: float, fracture_energy: float, length: float) -> float:
    """F / (Gc * length): 1 for the seed's Griffith identity on a flat crack (section 5)."""
    return float(failure_energy) / (float(fracture_energy) * float(length))


def energy_density_peak(W, damage, x, y, tips, *, intact_below: float = 1e-6):
    """Where W is largest over the intact material (nodes with damage below `intact_below`).

    Returns (point (x, y), distance to the nearest tip, whether it lies ahead (x > tip x)
    of that tip). Distance and ahead are None when there is no tip.
    """
    W, damage = np.asarray(W), np.asarray(damage)
    masked = np.where(damage < intact_below, W, -np.inf)
    i, j = np.unravel_index(np.argmax(masked), masked.shape)
    point = np.asarray([x[i], y[j]], dtype=np.float64)
    tips = np.asarray(tips).reshape(-1, 2)
    if not len(tips):
        return (float(point[0]), float(point[1])), None, None
    d = np.linalg.norm(tips - point, axis=1)
    k = int(np.argmin(d))
    return (float(point[0]), float(point[1])), float(d[k]), bool(point[0] > tips[k, 0])


def _connected(mask: np.ndarray, seeds: np.ndarray, reach: int = 2) -> np.ndarray:
    """The nodes of `mask` linked to `seeds` through nodes of `mask` at most `reach` grid
    steps apart (a crack traced at a threshold can miss a node here and there)."""
    grown = seeds & mask
    n = grown.shape
    while True:
        padded = np.pad(grown, reach)
        near = np.zeros_like(grown)
        for dx in range(-reach, reach + 1):
            for dy in range(-reach, reach + 1):
                near |= padded[reach + dx : reach + dx + n[0], reach + dy : reach + dy + n[1]]
        bigger = near & mask
        if (bigger == grown).all():
            return grown
        grown = bigger


def crack_angle(
    damage,
    x,
    y,
    tip,
    *,
    r_min: float,
    r_max: float,
    threshold: float = 0.2,
    behind: float = 100.0,
) -> dict:
    """The direction of the crack that leaves a notch tip, from a damage field [nx, ny].

    The crack is the set of cracked nodes (damage > threshold; 0.2 by default, below
    CRACK_THRESHOLD: beside a crack at 45 degrees to the grid a node loses only ~0.28 of
    its bond weight at m = 3) not behind the tip (more
    than `behind` degrees from +x: the notch's own cut) and linked to it through cracked
    nodes at most two grid steps apart, from those within r_min of it; its nodes
    r_min..r_max (m) from the tip give the direction (their distance-weighted mean).

    Returns:
        {angle (degrees from +x, counter-clockwise; the notch axis being +x), spread (the
        weighted standard deviation of the nodes' angles, degrees), nodes (how many were
        fitted), reach (m: the farthest node of the crack from the tip)}; angle NaN where
        no crack leaves the tip.
    """
    d = np.asarray(damage)
    X, Y = np.meshgrid(np.asarray(x), np.asarray(y), indexing="ij")
    dx, dy = X - tip[0], Y - tip[1]
    r = np.hypot(dx, dy)
    theta = np.degrees(np.arctan2(dy, dx))
    ahead = (d > threshold) & (np.abs(theta) <= behind)
    crack = _connected(ahead | ((d > threshold) & (r < r_min)), (d > threshold) & (r < r_min))
    crack &= ahead
    reach = float(r[crack].max()) if crack.any() else 0.0
    near = crack & (r >= r_min) & (r <= r_max)
    if not near.any():
        return dict(angle=float("nan"), spread=float("nan"), nodes=0, reach=reach)
    w = r[near]
    ux, uy = np.sum(w * dx[near] / r[near]), np.sum(w * dy[near] / r[near])
    angle = float(np.degrees(np.arctan2(uy, ux)))
    spread = float(np.sqrt(np.average((theta[near] - angle) ** 2, weights=w)))
    return dict(angle=angle, spread=spread, nodes=int(near.sum()), reach=reach)
