"""A penny-shaped crack in a glass block under tension, at equilibrium: the crack's opening
against Sneddon's solution (the load at which it grows: penny_growth.py).

    python examples/penny_crack.py [--nodes 24] [--radius 6] [--out DIR]

The block has `--nodes` nodes per side (h = 1 mm), the flat disc crack of `--radius`
spacings lies at its centre, normal to z. The bottom three layers are held, the top three
pulled up in z (their x and y free). The model is the 3D lattice calibration
(calibration/glass_3d_fit.toml: mu = 2E/5, Gc = 135 J/m^2 measured on the cubic lattice,
nu = 1/4), so the comparison is with the continuum of the same moduli.

Opening: Sneddon's crack in an infinite body under remote stress sigma opens by
delta(r) = 8 (1 - nu^2) sigma sqrt(a^2 - r^2) / (pi E). The run's opening is the jump of
u_z between the two node layers beside the crack, less what an uncracked layer stretches
(sigma h / E); sigma is the pulled grip's reaction over the block's section. A fit of
delta^2 = c^2 (a_eff^2 - r^2) over r < 0.8 a gives the profile's scale c against Sneddon's
8 (1 - nu^2) sigma / (pi E), and the effective radius a_eff (the nonlocal crack reaches
about a spacing further than the cut bonds).
"""

import argparse
import os
import pathlib
import tomllib

import jax
import numpy as np

import pdfrac_jax as pf

ROOT = pathlib.Path(__file__).resolve().parents[1]
NU = 0.25
E = 72e9


def penny_scene(nodes: int, radius: int, *, pull: float, steps: int, law: str) -> pf.Scene:
    h = 1e-3
    side = nodes * h
    fit = tomllib.loads((ROOT / "calibration" / "glass_3d_fit.toml").read_text())
    fit["model"]["degradation"] = law
    band = 3 * h
    return pf.Scene.from_dict(
        {
            "title": f"penny crack a = {radius} h in a {nodes}^3 glass block",
            "precision": "float64",
            "grid": {"spacing": h, "horizon": 3 * h},
            "body": {"shape": "box", "lower": [0, 0, 0], "upper": [side] * 3},
            "precrack": [{"center": [side / 2] * 3, "normal": [0, 0, 1], "radius": radius * h}],
            "material": fit["material"],
            "model": fit["model"],
            "motion": [
                {
                    "name": "held",
                    "region": {"shape": "box", "lower": [0, 0, 0], "upper": [side, side, band]},
                    "kind": "displacement",
                    "components": ["x", "y", "z"],
                    "value": [0.0, 0.0, 0.0],
                },
                {
                    "name": "pulled",
                    "region": {
                        "shape": "box",
                        "lower": [0, 0, side - band],
                        "upper": [side, side, side],
                    },
                    "kind": "displacement",
                    "components": ["z"],
                    "value": [pull],
                    "time_function": "ramp",
                    "duration": 1.0,
                },
            ],
            "time": {"scheme": "quasi_static", "end": 1.0, "load_steps": steps},
            "output": {"fields": ["u"]},
        }
    )


def opening(setup, u, reaction) -> dict:
    """The opening profile against Sneddon's, and the fitted scale and radius."""
    lattice = setup.simulation.lattice
    h = float(lattice.spacing)
    x, y, _ = lattice.coordinates()
    nodes = lattice.shape[0]
    side = nodes * h
    crack = setup.scene.precrack[0]
    a = crack.radius
    sigma = reaction / side**2
    k = nodes // 2  # node layers k - 1 and k lie either side of the crack plane
    jump = u[2, :, :, k] - u[2, :, :, k - 1] - sigma * h / E
    r = np.hypot(*np.meshgrid(x - side / 2, y - side / 2, indexing="ij"))
    inner = r < 0.8 * a
    slope, intercept = np.polyfit(r[inner] ** 2, jump[inner] ** 2, 1)
    scale = float(np.sqrt(-slope))
    sneddon_scale = 8 * (1 - NU**2) * sigma / (np.pi * E)
    return dict(
        sigma=sigma,
        radius=a,
        centre=float(jump[r < 0.75 * h].mean()),
        sneddon_centre=sneddon_scale * a,
        scale=scale,
        sneddon_scale=sneddon_scale,
        effective_radius=float(np.sqrt(intercept) / scale),
        profile=(r[r < 1.5 * a].ravel(), jump[r < 1.5 * a].ravel()),
    )


def plot(result, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    r, delta = result["profile"]
    a = result["radius"]
    fig, ax = plt.subplots(figsize=(6.5, 4.2))
    ax.plot(r * 1e3, delta * 1e6, ".", ms=3, label="run (node pairs across the crack)")
    s = np.linspace(0, a, 200)
    ax.plot(s * 1e3, result["sneddon_scale"] * np.sqrt(a**2 - s**2) * 1e6, "k-", label="Sneddon")
    ax.set(xlabel="r (mm)", ylabel="opening (um)", title="penny crack opening")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--nodes", type=int, default=24, help="nodes per side of the block")
    parser.add_argument("--radius", type=int, default=6, help="crack radius in spacings")
    parser.add_argument("--out", default=None, help="folder for penny_crack.png")
    args = parser.parse_args(argv)
    jax.config.update("jax_enable_x64", True)

    scene = penny_scene(args.nodes, args.radius, pull=2e-6, steps=1, law="elastic")
    setup = scene.build()
    qs = pf.quasi_static(setup, save_u=True)
    result = opening(setup, np.asarray(qs.fields["u"][-1]), float(qs.reactions[-1, 1, 2]))
    print(f"{scene.title}: {setup.simulation.lattice.n_nodes} nodes, {qs.wall_time:.1f} s")
    print(f"remote stress: {result['sigma'] / 1e6:.3f} MPa (grip reaction / section)")
    centre_error = result["centre"] / result["sneddon_centre"] - 1
    print(
        f"centre opening: {result['centre'] * 1e6:.4f} um, Sneddon "
        f"{result['sneddon_centre'] * 1e6:.4f} um ({centre_error:+.1%})"
    )
    print(
        f"profile scale: {result['scale']:.4e}, Sneddon {result['sneddon_scale']:.4e} "
        f"({result['scale'] / result['sneddon_scale'] - 1:+.1%}); effective radius "
        f"{result['effective_radius'] / 1e-3:.2f} mm for a = {result['radius'] / 1e-3:.2f} mm"
    )
    if args.out:
        os.makedirs(args.out, exist_ok=True)
        plot(result, os.path.join(args.out, "penny_crack.png"))
        print(f"figure: {os.path.join(args.out, 'penny_crack.png')}")


if __name__ == "__main__":
    main()
