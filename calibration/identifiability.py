"""What the inverse plate's record can identify: the loss over planes of factors (the
valley a fit follows), along the least- and best-determined directions, and which
observables separate C from beta.

The plate is `inverse_plate.toml` (float64, the time-integrated law); the record is
noise-free and made by the plate itself (truth: every factor 1). The landscape uses the
observables the inverse jobs fit (probe u, K, crack extent); the per-observable table
adds E and the damage integral.

    python calibration/identifiability.py [--points 21] [--out calibration]

Writes OUT/identifiability_report.txt and OUT/identifiability.png.
"""

import argparse
import os
import tempfile
import time

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

import pdfrac_jax as pf  # noqa: E402
from pdfrac_jax.calibrate import (  # noqa: E402
    loss_landscape,
    observable_sensitivity,
    write_record,
)

HERE = os.path.dirname(os.path.abspath(__file__))
POINTS = [[0.10, 0.09], [0.15, 0.05], [0.06, 0.02], [0.08, 0.05]]
FITTED = ["probe_u", "kinetic", "crack_extent"]
ALL = ["probe_u", "kinetic", "elastic", "damage_integral", "crack_extent"]
NAMES = ("beta", "bond_energy", "load")  # sorted, as the fit orders them


def plane(setup, record, x_name, y_name, values):
    """Loss on the (x, y) plane of factors `values` x `values`, the third factor 1."""
    X, Y = np.meshgrid(values, values, indexing="xy")
    factors = {k: np.ones(X.size) for k in NAMES}
    factors[x_name], factors[y_name] = X.ravel(), Y.ravel()
    return loss_landscape(setup, record, factors).reshape(X.shape)


def line(setup, record, direction, offsets):
    """Loss at exp(t * direction) for t in `offsets` (log-factors, `direction` over NAMES)."""
    factors = {k: np.exp(offsets * d) for k, d in zip(NAMES, direction, strict=True)}
    return loss_landscape(setup, record, factors)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=21, help="grid points per axis")
    parser.add_argument("--steps", type=int, default=200, help="steps of the record")
    parser.add_argument("--out", default=HERE)
    args = parser.parse_args(argv)
    start = time.perf_counter()
    setup = pf.load_scene(os.path.join(HERE, "inverse_plate.toml")).build()
    lines = [
        "What the inverse plate's record identifies (calibration/identifiability.py; "
        f"{args.steps} steps, observations every 10; truth: factors 1)"
    ]
    with tempfile.TemporaryDirectory() as tmp:
        fitted, every_one = os.path.join(tmp, "fitted.h5"), os.path.join(tmp, "all.h5")
        for path, names in ((fitted, FITTED), (every_one, ALL)):
            write_record(path, setup, names, every=10, n_steps=args.steps, probe_points=POINTS)
        table = observable_sensitivity(setup, every_one, dict.fromkeys(NAMES, 1.0))
        fit_only = observable_sensitivity(setup, fitted, dict.fromkeys(NAMES, 1.0))["all"]
        weakest = fit_only["gauss_newton"]["eigenvectors"][:, 0]
        strongest = fit_only["gauss_newton"]["eigenvectors"][:, -1]
        offsets = np.linspace(-0.4, 0.4, 4 * (args.points // 2) + 1)
        along_weak = line(setup, fitted, weakest, offsets)
        along_strong = line(setup, fitted, strongest, offsets)
        values = np.exp(np.linspace(np.log(0.6), np.log(1.6), args.points))
        load_beta = plane(setup, fitted, "load", "beta", values)
        load_energy = plane(setup, fitted, "load", "bond_energy", values)

    lines.append(
        "Per observable, alone: |d r / d log-factor| (r: that series' weighted misfit, "
        "the square root of its share of the loss) and its own Gauss-Newton correlations "
        "and condition number at the truth"
    )
    lines.append(
        "  observable        | beta     | C        | load     | C/beta | C/load | beta/load "
        "| condition"
    )
    for name, entry in table.items():
        s, gn = entry["sensitivity"], entry["gauss_newton"]
        c = gn["correlation"]
        lines.append(
            f"  {name:17s} | {s['beta']:.2e} | {s['bond_energy']:.2e} | {s['load']:.2e} "
            f"| {c[0, 1]:+.3f} | {c[1, 2]:+.3f} | {c[0, 2]:+.3f}    | {gn['condition']:.2e}"
        )
    gn = fit_only["gauss_newton"]
    lines.append(
        "The jobs' observables (probe u, K, crack extent): condition number "
        f"{gn['condition']:.3e}; least-determined direction in log-factors "
        + ", ".join(f"{k} {v:+.3f}" for k, v in zip(NAMES, weakest, strict=True))
        + "; best-determined "
        + ", ".join(f"{k} {v:+.3f}" for k, v in zip(NAMES, strongest, strict=True))
    )
    for t in (0.05, 0.1, 0.2, 0.4):
        i = int(np.argmin(np.abs(offsets - t)))
        j = int(np.argmin(np.abs(offsets + t)))
        lines.append(
            f"  loss at {t:+.2f} / {-t:+.2f} in log along the valley: {along_weak[i]:.3e} / "
            f"{along_weak[j]:.3e}; across it (best-determined): {along_strong[i]:.3e} / "
            f"{along_strong[j]:.3e}"
        )
    floor = np.argmin(load_beta, axis=0)  # for each load factor, the beta of least loss
    lines.append(
        "Valley floor on the (load, beta) plane at C x 1 (load: beta of least loss, loss): "
        + "; ".join(
            f"{values[i]:.3f}: {values[floor[i]]:.3f}, {load_beta[floor[i], i]:.2e}"
            for i in range(0, args.points, max(1, args.points // 7))
        )
    )
    floor = np.argmin(load_energy, axis=0)
    lines.append(
        "Valley floor on the (load, C) plane at beta x 1 (load: C of least loss, loss): "
        + "; ".join(
            f"{values[i]:.3f}: {values[floor[i]]:.3f}, {load_energy[floor[i], i]:.2e}"
            for i in range(0, args.points, max(1, args.points // 7))
        )
    )
    evaluations = along_weak.size * 2 + load_beta.size * 2
    lines.append(
        f"{evaluations} forward runs (batched, 64 a compile) and two Jacobians in "
        f"{time.perf_counter() - start:.0f} s on this machine"
    )
    report = "\n".join(lines)
    os.makedirs(args.out, exist_ok=True)
    with open(os.path.join(args.out, "identifiability_report.txt"), "w") as f:
        f.write(report + "\n")
    print(report)
    draw(args.out, values, load_beta, load_energy, offsets, along_weak, along_strong)


def draw(out, values, load_beta, load_energy, offsets, along_weak, along_strong):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(15, 4.6))
    for ax, grid, label in (
        (axes[0], load_beta, "beta factor (C x 1)"),
        (axes[1], load_energy, "bond energy factor C (beta x 1)"),
    ):
        levels = np.arange(-6, 1.01, 0.5)
        cs = ax.contourf(values, values, np.log10(np.maximum(grid, 1e-12)), levels=levels)
        ax.plot(values, values[np.argmin(grid, axis=0)], "w.--", lw=1, label="valley floor")
        ax.plot([1], [1], "r+", ms=12, mew=2, label="truth")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("load factor")
        ax.set_ylabel(label)
        ax.legend(loc="upper left", fontsize=8)
        fig.colorbar(cs, ax=ax, label="log10 loss")
    axes[2].semilogy(offsets, np.maximum(along_weak, 1e-16), label="along the valley (weakest)")
    axes[2].semilogy(offsets, np.maximum(along_strong, 1e-16), label="across it (strongest)")
    axes[2].set_xlabel("t: log-factors exp(t * direction)")
    axes[2].set_ylabel("loss")
    axes[2].legend(fontsize=8)
    axes[2].set_title("Gauss-Newton directions at the truth", fontsize=10)
    fig.suptitle("Inverse plate: the fit's loss (probe u, K, crack extent; 200 steps)")
    fig.tight_layout()
    fig.savefig(os.path.join(out, "identifiability.png"), dpi=110)


if __name__ == "__main__":
    main()
