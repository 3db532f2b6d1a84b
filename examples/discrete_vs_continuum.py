"""Continuum formulas vs what the lattice really has, at m = eps/h = 2, 3, 4, 6.

    python examples/discrete_vs_continuum.py

Glass of the seed (mu = 27 GPa, Gc = 135 J/m^2, rho = 2440 kg/m^3), the closed-form
standard-convention calibration with J = 1 - s, h = 2 mm. Fracture energy is the energy
to break every bond crossing a straight line (along x, and at 45 degrees), each bond
taking g(3 r_c) = 0.989 C as it does under the seed's instant-break rule.
"""

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import pdfrac_jax as pf  # noqa: E402
from pdfrac_jax.calibrate import continuum_strength, effective_properties  # noqa: E402


def main():
    mu, gc, rho, h = 27e9, 135.0, 2440.0, 2e-3
    J = pf.LinearInfluence()
    C = float(pf.calibrate.bond_energy_for(gc, J, 2))
    k = float(pf.calibrate.bond_stiffness_for(mu, J, 2))
    model = pf.Model(
        pf.ExponentialPotential.from_stiffness(jnp.asarray(C), jnp.asarray(k)),
        jnp.asarray(rho),
        J,
        pf.InstantBreak(3.0),
    )
    gc_break = gc * (1 - np.exp(-4.5))
    print(
        f"continuum: mu = {mu:.4g} Pa, C1111 = {3 * mu:.4g} Pa, c_P = {np.sqrt(3 * mu / rho):.1f}"
        f" m/s, c_S = {np.sqrt(mu / rho):.1f} m/s, Gc = {gc} J/m^2 ({gc_break:.2f} with "
        "g(3 r_c))"
    )
    print(
        f"{'m':>3} {'mu':>10} {'C1111':>10} {'c_P':>10} {'c_S':>10} {'Gc(0)':>10} {'Gc(45)':>10}"
        f" {'sigma_F':>12} {'sigma_F cont.':>14}   (errors vs continuum)"
    )
    for m in (2, 3, 4, 6):
        p = {k: float(v) for k, v in effective_properties(model, h, m * h).items() if k != "tensor"}
        sc = float(continuum_strength(model, m * h))
        print(
            f"{m:>3} {p['shear_modulus'] / mu - 1:>+10.2%} {p['C1111'] / (3 * mu) - 1:>+10.2%} "
            f"{p['p_wave_speed'] / np.sqrt(3 * mu / rho) - 1:>+10.2%} "
            f"{p['s_wave_speed'] / np.sqrt(mu / rho) - 1:>+10.2%} "
            f"{p['fracture_energy'] / gc_break - 1:>+10.2%} "
            f"{p['fracture_energy_45'] / gc_break - 1:>+10.2%} "
            f"{p['strength'] / 1e6:>10.2f}MPa {sc / 1e6:>12.2f}MPa"
        )


if __name__ == "__main__":
    main()
