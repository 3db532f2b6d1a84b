"""The load at which a penny-shaped crack grows, against Griffith's, over block sizes.

    python examples/penny_growth.py [--sizes 24,32,40,48] [--tolerance 0.01] [--out DIR]

Each block has N^3 nodes (h = 1 mm) and a disc crack of radius a = N/4 spacings at its
centre, normal to z; the blocks are geometrically similar (a / half-width = 0.5) while
the model's own length, the horizon eps = 3h, stays fixed: a size-effect series. The grips
and the model are those of penny_crack.py (the 3D lattice calibration, Gc = 135 J/m^2).

Griffith's load of each block: elastic equilibria (no breaking) at radii a - h, a, a + h
give the block's compliance C = grip displacement / grip force, and its energy release
rate at fixed grips G = F^2 / 2 dC/dA (a central difference, dA = pi ((a + h)^2 -
(a - h)^2)). Griffith's criterion G = Gc gives sigma_G; Sneddon's infinite body gives
sigma_c = sqrt(pi E Gc / (4 (1 - nu^2) a)).

Growth: the grip displacement goes up in load steps (`pf.quasi_static`, instant breaking),
each from the last accepted equilibrium; a step that breaks bonds is halved until the
displacement is bracketed to `--tolerance`. Initiation is the last equilibrium before the
first bond beyond the cut breaks; past it the crack grows stably, and the peak is the
largest stress held before a load step where it runs (a step `quasi_static` flags
unstable), bracketed the same way. sigma is the grip force over the block's section.

Size effect: a cohesive crack obeys Griffith once a is large against the cohesive length
l = E Gc / sigma_F^2; below, the growth load falls short of Griffith's. The script fits
1 / sigma_peak^2 = k (a + c_f) over the sizes (Bazant's law, LEFM with the crack lengthened
by c_f) and compares the slope k with Griffith's, gamma / Gc, where gamma = G / (sigma^2 a)
is the blocks' slope of G / sigma^2 against a.
"""

import argparse
import os
import time

import equinox as eqx
import jax
import numpy as np
from penny_crack import NU, E, penny_scene

import pdfrac_jax as pf

GC = 135.0  # J/m^2, the calibration's
H = 1e-3


def compliance_release_rate(nodes: int, radius: int) -> dict:
    """G / sigma^2 of the block at fixed grips, from the elastic compliance at a +- h."""
    compliance = {}
    for r in (radius - 1, radius, radius + 1):
        record = pf.quasi_static(penny_scene(nodes, r, pull=2e-6, steps=1, law="elastic").build())
        compliance[r] = 2e-6 / float(record.reactions[-1, 1, 2])
    a, side = radius * H, nodes * H
    slope = (compliance[radius + 1] - compliance[radius - 1]) / (
        np.pi * ((a + H) ** 2 - (a - H) ** 2)
    )
    return dict(
        g=side**4 / 2 * slope,  # G / sigma^2 (m^3/N): F = sigma side^2
        stress_per_pull=1.0 / (compliance[radius] * side**2),  # Pa per m of grip displacement
    )


def load_until_it_runs(setup, side: float, *, tolerance: float, first_step: float = 0.1):
    """Adaptive load steps in the load time t (the grip displacement's ramp), each
    failing step halved until it is `tolerance` (relative, in t) past the last accepted
    one. Returns the accepted equilibria's (t, sigma, bonds broken) and the stresses at
    initiation (the last before any bond beyond the cut breaks) and at the peak."""
    t, step, initiation, peak = 0.0, first_step, None, None
    accepted = [(0.0, 0.0, 0)]
    while peak is None:
        trial = t + step
        if trial > 1.0:  # the grip's ramp ends at t = 1: Sneddon's sigma_c, were it elastic
            raise RuntimeError(f"the crack did not run by sigma = {accepted[-1][1]:.4g} Pa")
        record = pf.quasi_static(setup, [trial], max_rounds=30, max_relaxation=3000)
        broke, unstable = int(record.broken[0]), bool(record.unstable[0])
        sigma = float(record.reactions[0, 1, 2]) / side**2
        accept = broke == 0 if initiation is None else not unstable
        if not accept and step > tolerance * max(t, first_step):
            step /= 2
            continue
        if not accept and initiation is None:
            initiation = accepted[-1][1]
            step, accept = 4 * step, not unstable  # the breaks settled: it grows stably
        if not accept:
            peak = max(s for _, s, _ in accepted)
            continue
        t = trial
        setup = eqx.tree_at(lambda s: s.state, setup, record.state)
        accepted.append((t, sigma, broke))
    return accepted, initiation, peak


def grow(nodes: int, tolerance: float) -> dict:
    radius = nodes // 4
    a, side = radius * H, nodes * H
    start = time.perf_counter()
    lefm = compliance_release_rate(nodes, radius)
    sneddon = np.sqrt(np.pi * E * GC / (4 * (1 - NU**2) * a))
    griffith = np.sqrt(GC / lefm["g"])
    pull = sneddon / lefm["stress_per_pull"]  # t = 1: Sneddon's sigma_c, were it elastic
    setup = penny_scene(nodes, radius, pull=pull, steps=1, law="instant_break").build()
    accepted, initiation, peak = load_until_it_runs(setup, side, tolerance=tolerance)
    return dict(
        nodes=nodes,
        a=a,
        g=lefm["g"],
        sneddon=sneddon,
        griffith=griffith,
        initiation=initiation,
        peak=peak,
        steps=len(accepted) - 1,
        wall=time.perf_counter() - start,
        curve=np.asarray([(t * pull, s) for t, s, _ in accepted]),
    )


def size_effect(rows) -> dict:
    """gamma, the slope of the blocks' G / sigma^2 against a, and (two sizes or more) a
    fit of 1/sigma_peak^2 = k (a + c_f) with Griffith's slope gamma / Gc beside it."""
    a = np.array([r["a"] for r in rows])
    g = np.array([r["g"] for r in rows])
    if len(rows) == 1:
        return dict(gamma=g[0] / a[0])
    gamma, g_0 = np.polyfit(a, g, 1)
    k, intercept = np.polyfit(a, [1 / r["peak"] ** 2 for r in rows], 1)
    return dict(gamma=gamma, g_0=g_0, k=k, c_f=intercept / k, griffith_k=gamma / GC)


def plot(rows, fit, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    a = np.array([r["a"] for r in rows])
    fig, (left, right) = plt.subplots(1, 2, figsize=(10, 4))
    for key, style, label in (
        ("peak", "o", "peak (run)"),
        ("initiation", "s", "first break (run)"),
        ("griffith", "^", "Griffith, this block (G from the compliance)"),
        ("sneddon", "v", "Griffith, Sneddon's infinite body"),
    ):
        left.plot(a * 1e3, [1e12 / r[key] ** 2 for r in rows], style, label=label)
    span = np.linspace(0, a.max() * 1.3, 50)
    fitted = 1e12 * fit["k"] * (span + fit["c_f"])
    left.plot(span * 1e3, fitted, "k-", lw=1, label="peaks' fit k (a + c_f)")
    lefm = 1e12 * (fit["gamma"] * span + fit["g_0"]) / GC
    left.plot(span * 1e3, lefm, "k--", lw=1, label="Griffith's slope (G / sigma^2 fit) / Gc")
    left.set(xlabel="crack radius a (mm)", ylabel="1 / sigma^2 (1 / MPa^2)", ylim=(0, None))
    left.legend(fontsize=7, loc="upper left")
    for r in rows:
        curve = r["curve"]
        right.plot(curve[:, 0] * 1e6, curve[:, 1] / 1e6, ".-", ms=3, label=f"{r['nodes']}^3")
    right.set(xlabel="grip displacement (um)", ylabel="sigma (MPa)", title="load steps accepted")
    right.legend(fontsize=7)
    for ax in (left, right):
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--sizes", default="24,32,40,48", help="nodes per side, comma-separated")
    parser.add_argument("--tolerance", type=float, default=0.01, help="bracket, relative")
    parser.add_argument("--out", default=None, help="folder for penny_growth.png")
    args = parser.parse_args(argv)
    jax.config.update("jax_enable_x64", True)
    rows = []
    print("block  a (mm)  sigma_c Sneddon  sigma_G block  initiation  peak (MPa)  "
          "peak/sigma_G  peak/sigma_c  steps  wall (s)")  # fmt: skip
    for nodes in (int(n) for n in args.sizes.split(",")):
        r = grow(nodes, args.tolerance)
        rows.append(r)
        mpa = [r[key] / 1e6 for key in ("sneddon", "griffith", "initiation", "peak")]
        print(
            f"{nodes}^3  {r['a'] * 1e3:6.1f}  {mpa[0]:15.2f}  {mpa[1]:13.2f}  {mpa[2]:10.2f}"
            f"  {mpa[3]:10.2f}  {mpa[3] / mpa[1]:12.3f}  {mpa[3] / mpa[0]:12.3f}"
            f"  {r['steps']:5d}  {r['wall']:8.0f}",
            flush=True,
        )
    fit = size_effect(rows)
    gamma_sneddon = 4 * (1 - NU**2) / (np.pi * E)
    print(
        f"G / sigma^2 against a: slope gamma = {fit['gamma']:.4e} m^2/N "
        f"({fit['gamma'] / gamma_sneddon:.3f} x Sneddon's)"
    )
    if "k" in fit:
        print(
            f"size effect: 1/sigma_peak^2 = k (a + c_f), k = {fit['k']:.4e}, Griffith's "
            f"gamma / Gc = {fit['griffith_k']:.4e} "
            f"(k / Griffith = {fit['k'] / fit['griffith_k']:.3f}), c_f = {fit['c_f'] * 1e3:.2f} mm"
        )
    if args.out and "k" in fit:
        os.makedirs(args.out, exist_ok=True)
        plot(rows, fit, os.path.join(args.out, "penny_growth.png"))
        print(f"figure: {os.path.join(args.out, 'penny_growth.png')}")


if __name__ == "__main__":
    main()
