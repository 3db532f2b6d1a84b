"""A gradient through the dynamics: d(kinetic energy at the end)/d(load amplitude) for an
elastic plate (no bond breaks), by jax.grad through `pf.advance`, against central finite
differences.

    python examples/gradient.py [--steps 60]
"""

import argparse

import equinox as eqx
import jax
import jax.numpy as jnp

import pdfrac_jax as pf

jax.config.update("jax_enable_x64", True)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--steps", type=int, default=60)
    args = parser.parse_args(argv)

    data = pf.load_scene("small").to_dict()
    data["precision"] = "float64"
    data["model"] = {"degradation": "elastic"}
    setup = pf.Scene.from_dict(data).build()
    sim, state0 = setup.simulation, setup.state

    def final_kinetic_energy(scale):
        # Every load's field times `scale`: an array of the Setup, so JAX differentiates it.
        scaled = eqx.tree_at(
            lambda s: [load.field for load in s.loads],
            sim,
            [load.field * scale for load in sim.loads],
        )
        return pf.physics.kinetic_energy(scaled, pf.advance(scaled, state0, args.steps))

    scale = jnp.asarray(1.0)
    value, grad = jax.value_and_grad(final_kinetic_energy)(scale)
    step = 1e-4
    fd = (final_kinetic_energy(scale + step) - final_kinetic_energy(scale - step)) / (2 * step)
    print(f"K after {args.steps} steps: {float(value):.6g} J/m")
    print(
        f"dK/dscale: autodiff {float(grad):.8g}, central differences {float(fd):.8g} "
        f"(rel. diff {abs(float(grad) / float(fd) - 1):.1e})"
    )
    return float(grad), float(fd), float(value)


if __name__ == "__main__":
    main()
