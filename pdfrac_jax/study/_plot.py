"""The accuracy study's figure: what each knob costs against what it errs, as a front.

Two panels (branching-time error and tip-track RMS against the reference, each over the
wall time of the 0.3e9 run, log-log); one marker per knob family, each point labelled
by a number listed beside the plot (labels on the points overlapped), the points that no
other beats in both cost and error joined as the front, and the presets ringed.
"""

import csv
import math

# The presets are points of the h series: fast = h 4 mm, default = the baseline,
# accurate = h 1 mm (the reference rerun).
PRESET_LABELS = {"h = 4 mm": "fast", "h = 1 mm": "accurate"}


def read_rows(path: str) -> list[dict]:
    """The study's rows from its accuracy.csv (numbers as floats, '' as NaN)."""
    rows = []
    with open(path, newline="") as f:
        for raw in csv.DictReader(f):
            row = {}
            for key, value in raw.items():
                if key in ("knob", "label"):
                    row[key] = value
                    continue
                try:
                    row[key] = float(value) if value != "" else math.nan
                except ValueError:
                    row[key] = value
            rows.append(row)
    return rows


def _preset(row) -> str | None:
    if row["knob"] == "baseline":
        return "default"
    return PRESET_LABELS.get(row["label"]) if row["knob"].startswith("h ") else None


def _front(points):
    """Indices of the points no other point beats in both coordinates (lower is better)."""
    keep = []
    for i, (x, y) in enumerate(points):
        if not any(x2 <= x and y2 <= y and (x2, y2) != (x, y) for x2, y2 in points):
            keep.append(i)
    return sorted(keep, key=lambda i: points[i][0])


def plot_accuracy(rows: list[dict], path: str) -> None:
    """Write the figure to `path` (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import FixedLocator, FuncFormatter, NullLocator

    rows = [r for r in rows if not r.get("cost_only")]
    knobs = list(dict.fromkeys(r["knob"] for r in rows))
    markers = "osD^v<>ph*"
    fig = plt.figure(figsize=(12, 4.6))
    grid = fig.add_gridspec(1, 3, width_ratios=[1, 1, 0.9])
    axes = [fig.add_subplot(grid[0, 0]), fig.add_subplot(grid[0, 1])]
    legend_ax = fig.add_subplot(grid[0, 2])
    legend_ax.axis("off")
    numbered = {id(r): i + 1 for i, r in enumerate(rows)}
    panels = (
        ("branching_error", 1e6, "|branching time - reference| (us)"),
        ("tip_rms", 1e3, "tip track RMS against the reference (mm)"),
    )
    for ax, (key, scale, ylabel) in zip(axes, panels, strict=True):
        shown = [r for r in rows if math.isfinite(r[key]) and abs(r[key]) > 0]
        points = [(r["wall_s"], abs(r[key]) * scale) for r in shown]
        for j, (r, (x, y)) in enumerate(zip(shown, points, strict=True)):
            m = markers[knobs.index(r["knob"]) % len(markers)]
            ax.scatter(x, y, marker=m, s=36, color=f"C{knobs.index(r['knob']) % 10}", zorder=3)
            # Numbers around their points in turn: close points keep apart.
            offset = ((5, 4), (5, -10), (-13, 4), (-13, -10))[j % 4]
            ax.annotate(
                str(numbered[id(r)]), (x, y), xytext=offset, textcoords="offset points", fontsize=7
            )
            preset = _preset(r)
            if preset:
                ax.scatter(x, y, s=220, facecolors="none", edgecolors="k", lw=1.0, zorder=2)
                ax.annotate(
                    preset, (x, y), xytext=(-8, -14), textcoords="offset points", fontsize=8
                )
        front = _front(points)
        ax.plot(
            [points[i][0] for i in front], [points[i][1] for i in front], "k:", lw=0.8, zorder=1
        )
        ax.set_xscale("log")
        ax.set_yscale("log")
        ticks = [c * 10.0**e for e in range(-3, 4) for c in (1, 2, 5)]
        for axis in (ax.xaxis, ax.yaxis):  # 1-2-5 labels; log minor labels collided
            axis.set_major_locator(FixedLocator(ticks))
            axis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
            axis.set_minor_locator(NullLocator())
        ax.set_xlabel("wall time of the 0.3e9 run (s)")
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3, which="both")
    handles = [
        plt.Line2D([], [], ls="", marker=markers[i % len(markers)], color=f"C{i % 10}", label=k)
        for i, k in enumerate(knobs)
    ]
    handles.append(plt.Line2D([], [], ls=":", color="k", label="front (none beats it in both)"))
    handles.append(
        plt.Line2D([], [], ls="", marker="o", mfc="none", mec="k", ms=12, label="preset")
    )
    legend_ax.legend(handles=handles, loc="upper left", fontsize=8, frameon=False)
    lines = []
    for r in rows:
        name = f"{r['knob']}: {r['label']}".split(" (the seed")[0]
        if _preset(r) == "accurate":
            name += " = reference (error 0: off the axes)"
        lines.append(f"{numbered[id(r)]:2d}  {name[:58]}")
    legend_ax.text(0.0, 0.40, "\n".join(lines), va="top", family="monospace", fontsize=7)
    fig.suptitle(
        "What accuracy costs: the seed's plate, each knob against the reference run", fontsize=10
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
