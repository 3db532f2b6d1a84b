"""An inverse job on a quasi-static curve: the bond energy and the stiffness of the notched
bar `tension_static` fitted to its load-displacement record before the first bond breaks.

Each prediction is a sequence of equilibria (`pdfrac_jax.equilibrium`) at the record's
grip displacements with every bond intact, its Jacobian by the implicit function theorem
(`jax.jacrev`: one conjugate-gradient solve backwards per load time). The factors are
those of the dynamic inverse jobs (`pdfrac_jax.calibrate.with_factors`): `bond_energy`
scales C at a fixed stiffness g''(0) = 2 C beta (so Gc and r_c^2 scale with it), `beta`
scales beta at a fixed C (the stiffness with it). The curve's slope sees the stiffness;
its softening towards the peak (the potential's curvature at the notch tip) sees r_c:
together they separate the two. Levenberg-Marquardt on the log-factors from 20% off;
the report gives the recovered factors, their Gauss-Newton one-std errors and
correlation at the optimum (misfit variance times (J^T J)^-1), and for the noisy records
the spread over noise seeds beside them. Records:

  - synthetic: made by the fitting bar itself (truth: factors 1);
  - noisy: the same with Gaussian noise of 0.2% of the largest force, three seeds;
  - finer: made at half the spacing (the `accurate` preset: h = 0.5 mm, eps = 1.5 mm,
    120 x 40 nodes, its own calibration), fitted at h = 1 mm: the recovered factors are
    what the coarse lattice needs to draw the fine lattice's curve.

    python calibration/inverse_quasi_static.py [--out calibration] [--records synthetic,noisy,finer]

Writes OUT/inverse_quasi_static_report.txt.
"""

import argparse
import os
import time

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import pdfrac_jax as pf  # noqa: E402
from pdfrac_jax.calibrate import with_factors  # noqa: E402
from pdfrac_jax.scene import apply_preset  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
NAMES = ("bond_energy", "beta")
START = np.log([1.2, 0.8])  # 20% off
NOISE = 0.002  # of the largest force: a load cell of class 0.2
PULLED = 1  # the scene's pulled grip: its row in the reactions


def record(scene):
    """(load times, the pulled grip's force, N/m) before the first bond breaks."""
    run = pf.quasi_static(scene.build())
    intact = np.cumsum(run.broken) == 0
    return run.times[intact][1:], run.reactions[intact, PULLED, 0][1:]


def predictor(setup, times):
    """log-factors -> (the pulled grip's force at each load time, all bonds intact;
    whether every equilibrium converged)."""
    solve = jax.jit(pf.equilibrium)

    def forces(log_factors):
        factors = dict(zip(NAMES, jnp.exp(log_factors), strict=True))
        run = with_factors(setup, factors)
        state, out, ok = run.state, [], jnp.asarray(True)
        for t in times:  # each from the last: the start gets no gradient
            eq = solve(run.simulation, state, t)
            state = jax.lax.stop_gradient(eq.state)
            out.append(eq.reactions[PULLED, 0])
            ok = ok & eq.converged
        return jnp.stack(out), ok

    return forces


def fit(forces, target, scale, steps=20, largest_step=0.25):
    """Levenberg-Marquardt on the log-factors, each step at most `largest_step` in each
    (a trial where an equilibrium fails counts as refused); (log-factors, loss, J at the
    optimum, steps taken)."""
    jacobian = jax.jacrev(lambda theta: forces(theta)[0])
    theta, damping = jnp.asarray(START), 1e-3
    residual = (forces(theta)[0] - target) / scale
    loss = float(jnp.sum(residual**2))
    taken = 0
    for _ in range(steps):
        J = jacobian(theta) / scale
        normal = J.T @ J
        gradient = J.T @ residual
        while True:
            step = -jnp.linalg.solve(normal + damping * jnp.diag(jnp.diag(normal)), gradient)
            step = step * jnp.minimum(1.0, largest_step / jnp.max(jnp.abs(step)))
            trial = theta + step
            predicted, ok = forces(trial)
            trial_residual = (predicted - target) / scale
            trial_loss = float(jnp.sum(trial_residual**2)) if bool(ok) else np.inf
            if trial_loss < loss:
                theta, residual, loss, damping = trial, trial_residual, trial_loss, damping / 10
                taken += 1
                break
            damping *= 10
            if damping > 1e8:
                break
        if damping > 1e8 or float(jnp.max(jnp.abs(step))) < 1e-10:
            break
    return theta, loss, jacobian(theta) / scale, taken


def covariance(J, loss, n):
    """Gauss-Newton: misfit variance (loss / (n - 2)) times (J^T J)^-1."""
    return np.asarray(loss / max(n - 2, 1) * np.linalg.inv(np.asarray(J.T @ J)))


def describe(name, theta, loss, J, n, taken, seconds):
    cov = covariance(J, loss, n)
    std = np.sqrt(np.diag(cov))
    corr = cov[0, 1] / (std[0] * std[1])
    values = np.exp(np.asarray(theta))
    return (
        f"{name}: {taken} Levenberg-Marquardt steps, {seconds:.0f} s; loss {loss:.3e}; "
        + ", ".join(f"{k} {v:.5f}" for k, v in zip(NAMES, values, strict=True))
        + "; Gauss-Newton std "
        + ", ".join(f"{k} {100 * s:.3g}%" for k, s in zip(NAMES, std, strict=True))
        + f"; correlation {corr:+.3f}; condition of J^T J {np.linalg.cond(np.asarray(J.T @ J)):.3g}"
    ), values


def main(argv=None) -> dict:
    """Fit the records asked for; returns {record: recovered factors}."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=HERE)
    parser.add_argument(
        "--records", default="synthetic,noisy,finer", help="which records to fit (comma-separated)"
    )
    args = parser.parse_args(argv)
    records = args.records.split(",")
    start = time.perf_counter()
    scene = pf.load_scene("tension_static")
    times, truth = record(scene)
    setup = scene.build()
    forces = predictor(setup, times)
    scale = float(np.max(np.abs(truth)))
    lines = [
        "Inverse job on a quasi-static curve (calibration/inverse_quasi_static.py): the "
        "notched bar tension_static (h = 1 mm, float64), the pulled grip's force at the "
        f"{len(times)} load times before the first break (grip 1-{len(times)} um), "
        "factors on C (at fixed stiffness) and beta from 20% off (C x 1.2, beta x 0.8); "
        "residuals over the largest force"
    ]
    recovered = {}

    def one(name, fit_forces, target, n):
        t0 = time.perf_counter()
        theta, loss, J, taken = fit(fit_forces, target, scale)
        line, values = describe(name, theta, loss, J, n, taken, time.perf_counter() - t0)
        lines.append(line)
        recovered[name] = values

    if "synthetic" in records:
        one("synthetic", forces, truth, len(times))
    if "noisy" in records:
        for seed in (1, 2, 3):
            noise = NOISE * scale * np.random.default_rng(seed).standard_normal(truth.shape)
            one(f"noisy ({100 * NOISE:.2g}%, seed {seed})", forces, truth + noise, len(times))
        values = [v for k, v in recovered.items() if k.startswith("noisy")]
        spread = np.std(np.log(values), axis=0, ddof=1)
        lines.append(
            "spread over the three seeds (std of log-factors): "
            + ", ".join(f"{k} {100 * s:.3g}%" for k, s in zip(NAMES, spread, strict=True))
        )
    if "finer" in records:
        t0 = time.perf_counter()
        fine_times, fine = record(apply_preset(scene, "accurate"))
        made = time.perf_counter() - t0
        shared = np.isin(times, fine_times)  # the load times both records hold intact
        fine = fine[np.isin(fine_times, times[shared])]
        forces_shared = predictor(setup, times[shared])
        n = int(shared.sum())
        one(
            f"finer record (h = 0.5 mm, made in {made:.0f} s; {n} load times)",
            forces_shared,
            fine,
            n,
        )
        coarse = np.asarray(forces_shared(jnp.zeros(2))[0])
        lines.append(
            "the two lattices' curves at the true factors: the fine grid's force over the "
            "coarse grid's " + ", ".join(f"{a / b:.4f}" for a, b in zip(fine, coarse, strict=True))
        )
    lines.append(f"total {time.perf_counter() - start:.0f} s on this machine (2 cores)")
    report = "\n".join(lines)
    os.makedirs(args.out, exist_ok=True)
    with open(os.path.join(args.out, "inverse_quasi_static_report.txt"), "w") as f:
        f.write(report + "\n")
    print(report)
    return recovered


if __name__ == "__main__":
    main()
