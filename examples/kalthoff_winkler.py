"""Kalthoff-Winkler edge impact in 2D: a maraging-steel plate with two edge notches, the
strip between them driven at 16.5 m/s as the peers drive it (no impactor body); the
angle at which a crack leaves each notch tip, beside the experiment's ~70 degrees.

    python examples/kalthoff_winkler.py [--out DIR] [--spacing 0.5e-3] [--end 90e-6]
                                        [--thickness 9e-3]

With --thickness the plate is a 3D block of that thickness (z), 200 x 100 x 9 mm as in
Peridynamics.jl's tutorial: the notches are flat rectangles through the thickness, the
driven strip and its no-fail band boxes through it, the calibration the 3D closed form
(nu = 1/4), and the angle is read off every layer of nodes across the thickness (the
mid-layer's printed with the layers' range).

Plate 100 mm along the impact (x) by 200 mm (y), notches from (0, +-25 mm) to
(50 mm, +-25 mm), cut bonds at t = 0. Material: E = 190 GPa, rho = 8000 kg/m^3,
G0 = 22.2 kJ/m^2 and the bond model's nu = 1/3 (plane stress). The material law is the
seed's convex-concave potential (its general profile, bounded in tension and in
compression) with the closed-form calibration of the README's standard convention:
C^+ = 3 pi G0 (so that the lattice's Gc is G0 up to the discreteness), g''(0) = 48 mu
with mu = E / (2 (1 + nu)) (the exponential profile's 2 C beta with beta = 8 mu /
(pi G0)), and C^- = 10 C^+; J = 1 - s; bonds break at 3 r_c (tension only). The seed's
exponential profile g = C (1 - exp(-beta r^2)) is as soft in compression as in
tension: under the driven strip its bonds pass their compressive inflection, the strip
sinks into the plate and the energy residual grows to 4% (h = 1 mm) and 10% (0.5 mm)
by 60 us; the convex-concave profile holds compression and keeps it below 1e-3.
Drive: u_x velocity 16.5 m/s, ramped over 1 us (Borden et al. 2012), on a band of one
horizon at x = 0 between the notches, kept from breaking (a no-fail region, as at the
peers' loaded edges). The crack angle is read off the damage at the end from the
cracked nodes 3-25 mm from each tip that connect to it (`analysis.crack_angle`),
measured from the notch axis (+x); positive is away from the plate's mid-line.
"""

import argparse
import os

import numpy as np

import pdfrac_jax as pf
from pdfrac_jax import scene as sc
from pdfrac_jax.analysis import crack_angle

NOTCH_Y = 0.025
NOTCH_LENGTH = 0.05


def kalthoff_scene(
    spacing: float, end: float, speed: float = 16.5, thickness: float = 0.0
) -> pf.Scene:
    h = spacing
    eps = 3 * h
    inner = NOTCH_Y - 0.5 * h  # the driven strip stops short of the notch faces
    three_d = thickness > 0
    z = ((0.0,), (thickness,)) if three_d else ((), ())

    shape = "box" if three_d else "rectangle"

    def box(lower, upper):
        return sc.ShapeSpec(shape=shape, lower=(*lower, *z[0]), upper=(*upper, *z[1]))

    def notch(sign):
        if three_d:
            return sc.PrecrackSpec(
                lower=(0.0, sign * NOTCH_Y, 0.0), upper=(NOTCH_LENGTH, sign * NOTCH_Y, thickness)
            )
        return sc.PrecrackSpec(start=(0.0, sign * NOTCH_Y), end=(NOTCH_LENGTH, sign * NOTCH_Y))

    where = f"3D, {thickness * 1e3:g} mm thick" if three_d else "2D"
    return pf.Scene(
        title=f"Kalthoff-Winkler edge impact, {where}, {speed} m/s, h = {h * 1e3:g} mm",
        grid=sc.GridSpec(spacing=h, horizon=eps),
        body=sc.BodySpec(shape=shape, lower=(0.0, -0.1, *z[0]), upper=(0.1, 0.1, *z[1])),
        material=sc.MaterialSpec(youngs_modulus=190e9, fracture_energy=22.2e3, density=8000.0),
        model=sc.ModelSpec(potential="convex_concave", compression_ratio=10.0),
        precrack=tuple(notch(s) for s in (1.0, -1.0)),
        motion=(
            sc.MotionSpec(
                name="impact",
                region=box((0.0, -inner), (eps, inner)),
                kind="velocity",
                components=("x",),
                value=(speed,),
                time_function="ramp",
                duration=1e-6,
            ),
        ),
        no_fail=(sc.NoFailSpec(region=box((0.0, -inner), (eps, inner))),),
        time=sc.TimeSpec(end=end),
        output=sc.OutputSpec(every=end / 45, fields=("damage",), extra=()),
    )


def angles(damage, x, y, r_min: float = 3e-3, r_max: float = 25e-3) -> dict:
    """The crack angle at each notch tip: (degrees from +x, positive away from the
    mid-line) of the crack's nodes r_min..r_max (m) from the tip, with the fit's spread
    and the crack's reach from the tip."""
    out = {}
    for name, sign in (("upper", 1.0), ("lower", -1.0)):
        a = crack_angle(damage, x, y, (NOTCH_LENGTH, sign * NOTCH_Y), r_min=r_min, r_max=r_max)
        a["outward_angle"] = sign * a["angle"]
        out[name] = a
    return out


def plot(damage, x, y, result, title, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(4.6, 7.2))
    ax.imshow(
        damage.T,
        origin="lower",
        extent=[x[0] * 1e3, x[-1] * 1e3, y[0] * 1e3, y[-1] * 1e3],
        cmap="Greys",
        vmin=0,
        vmax=1,
    )
    for name, sign in (("upper", 1.0), ("lower", -1.0)):
        a = result[name]
        if np.isfinite(a["angle"]):
            t = np.radians(a["angle"])
            r = 40.0
            ax.plot(
                [NOTCH_LENGTH * 1e3, NOTCH_LENGTH * 1e3 + r * np.cos(t)],
                [sign * NOTCH_Y * 1e3, sign * NOTCH_Y * 1e3 + r * np.sin(t)],
                "r--",
                lw=1,
            )
            ax.text(
                NOTCH_LENGTH * 1e3 + r * np.cos(t) + 2,
                sign * NOTCH_Y * 1e3 + r * np.sin(t),
                f"{a['outward_angle']:.0f} deg",
                color="r",
                fontsize=9,
            )
    ax.annotate("", xy=(12, 0), xytext=(-2, 0), arrowprops=dict(arrowstyle="->", color="b"))
    ax.set(xlabel="x (mm)", ylabel="y (mm)")
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--spacing", type=float, default=0.5e-3, help="grid spacing h (m)")
    parser.add_argument("--end", type=float, default=90e-6, help="simulated time (s)")
    parser.add_argument("--out", default=None, help="folder for the run and the figure")
    parser.add_argument("--thickness", type=float, default=0.0, help="3D: thickness (m)")
    args = parser.parse_args(argv)

    scene = kalthoff_scene(args.spacing, args.end, thickness=args.thickness)
    setup = scene.build()
    pot = setup.simulation.model.potential
    output = None
    if args.out:
        os.makedirs(args.out, exist_ok=True)
        output = os.path.join(args.out, "kalthoff_winkler.h5")
    sol = pf.solve(setup, output=output, overwrite=True, keep_frames=True)
    lattice = setup.simulation.lattice
    x, y = lattice.coordinates()[:2]
    damage = sol.fields["damage"][-1]
    layers = []
    if lattice.dim == 3:  # every layer across the thickness; the mid-layer is reported
        layers = [angles(damage[:, :, k], x, y) for k in range(lattice.shape[2])]
        damage = damage[:, :, lattice.shape[2] // 2]
    result = angles(damage, x, y)
    e = sol.energies
    scale = e["kinetic"] + e["elastic"] + e["damage"] + np.abs(e["external_work"])
    residual = float(np.max(np.abs(e["residual"][1:]) / np.maximum(scale[1:], 1e-300)))
    print(
        f"{scene.title}: {lattice.shape} nodes, {setup.n_steps} steps of {setup.dt:.3g} s; "
        f"wall {sol.wall_time:.1f} s"
    )
    print(
        f"C+ = {float(pot.C_tension):.4g} J/m^2, C- = {float(pot.C_compression):.4g} J/m^2, "
        f"g''(0) = {float(pot.stiffness):.4g} J/m^3"
        + (" (3 pi G0 and 48 mu)" if lattice.dim == 2 else " (the 3D closed forms)")
    )
    for name in ("upper", "lower"):
        a = result[name]
        print(
            f"{name} notch tip: crack at {a['outward_angle']:.1f} deg from the notch axis "
            f"(outward; spread {a['spread']:.1f} deg, {a['nodes']} nodes, reach "
            f"{a['reach'] * 1e3:.1f} mm); experiment ~70 deg"
        )
    for name in ("upper", "lower") if layers else ():
        spread = [a[name]["outward_angle"] for a in layers]
        print(
            f"{name} notch tip over the {len(layers)} layers: {np.nanmin(spread):.1f} to "
            f"{np.nanmax(spread):.1f} deg (mean {np.nanmean(spread):.1f})"
        )
    print(f"energy residual: max {residual:.2e} of K + E + D + |W_ext|")
    unit = "N" if lattice.dim == 3 else "N/m"
    print(f"impact force at the end: {sol.reactions['impact']['force'][-1, 0]:.4g} {unit}")
    if args.out:
        path = os.path.join(args.out, "kalthoff_winkler.png")
        plot(damage, x, y, result, f"{scene.title}\ndamage at {sol.times[-1] * 1e6:.0f} us", path)
        print(f"figure: {path}")


if __name__ == "__main__":
    main()
