"""Static equilibrium and quasi-static loading: a bar in tension has the lattice's
modulus (less its free edges' softer layer, which vanishes as 1/width), the implicit
gradient agrees with central differences, bad input is refused in one line. The
notched bar pulled in load steps is tests/test_quasi_static.py's."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import pdfrac_jax as pf
from pdfrac_jax import scene as sc
from pdfrac_jax.calibrate import effective_properties, with_factors

H = 1e-3


def _bar(rows, *, pull=1e-5, notch=False, law="elastic", pulled_kind="displacement", ramp=False):
    """A glass bar 3 x its width long, its left grip held (x; y on its middle row) and
    its right grip pulled by `pull` in x (ramped over t in [0, 1] with ramp)."""
    width, grip = rows * H, 3 * H
    length = 3 * width
    box = dict(shape="rectangle")
    pulled = dict(time_function="ramp", duration=1.0) if ramp else {}
    return pf.Scene(
        precision="float64",
        grid=sc.GridSpec(spacing=H, horizon=3 * H),
        body=sc.BodySpec(shape="rectangle", lower=(0.0, 0.0), upper=(length, width)),
        material=sc.MaterialSpec(youngs_modulus=72e9, fracture_energy=135.0, density=2440.0),
        model=sc.ModelSpec(
            degradation=law, **({"failure_integral": 2e-9} if law == "time_integrated" else {})
        ),
        precrack=(sc.PrecrackSpec(start=(length / 2, 0.0), end=(length / 2, width / 4)),)
        if notch
        else (),
        motion=(
            sc.MotionSpec(
                name="fixed",
                region=sc.ShapeSpec(**box, lower=(0.0, 0.0), upper=(grip, width)),
                kind="displacement",
                components=("x",),
                value=(0.0,),
            ),
            sc.MotionSpec(
                name="pin",
                region=sc.ShapeSpec(
                    **box, lower=(0.0, 0.5 * width - 0.5 * H), upper=(grip, 0.5 * width + 0.5 * H)
                ),
                kind="displacement",
                components=("y",),
                value=(0.0,),
            ),
            sc.MotionSpec(
                name="pulled",
                region=sc.ShapeSpec(**box, lower=(length - grip, 0.0), upper=(length, width)),
                kind=pulled_kind,
                components=("x",),
                value=(pull,),
                **pulled,
            ),
        ),
        time=sc.TimeSpec(end=1e-6),
    ).build()


def _modulus(setup, eq):
    sim = setup.simulation
    x, _ = sim.lattice.coordinates()
    length, width = x[-1] + 0.5 * H, sim.lattice.shape[1] * H
    gauges = [int(np.argmin(np.abs(x - f * length))) for f in (1 / 3, 2 / 3)]
    ux = np.asarray(eq.state.u[0])
    strain = (ux[gauges[1]].mean() - ux[gauges[0]].mean()) / (x[gauges[1]] - x[gauges[0]])
    return float(eq.reactions[2, 0]) / width / strain


@pytest.mark.slow  # verification: two grids, 10-20 s of compiling each
def test_a_bar_in_tension_has_the_lattice_modulus():
    errors = {}
    for rows in (10, 20):
        setup = _bar(rows)
        eq = jax.jit(pf.equilibrium)(setup.simulation, setup.state, 1.0)
        assert bool(eq.converged) and int(eq.newton_steps) <= 4 and float(eq.residual) < 1e-7
        # the grips' forces balance
        np.testing.assert_allclose(eq.reactions[0, 0], -eq.reactions[2, 0], rtol=1e-8)
        props = effective_properties(setup.simulation.model, H, 3 * H)
        C = np.asarray(props["tensor"])
        lattice_E = float(C[0, 0, 0, 0] - C[0, 0, 1, 1] ** 2 / C[1, 1, 1, 1])
        errors[rows] = _modulus(setup, eq) / lattice_E - 1
    # Measured -4.61% and -2.32% (and -0.77% at 60 rows): the free edges' softer layer,
    # 0.46 spacings of the width. Extrapolated in 1 / rows: the lattice's modulus.
    assert -0.05 < errors[10] < errors[20] < -0.02
    slope = (errors[10] - errors[20]) / (1 / 10 - 1 / 20)
    assert abs(errors[20] - slope / 20) < 1e-3


def _plate_with_a_hole(radius_rows):
    """A glass plate 16 hole radii wide and twice as long, a hole at its centre, pulled
    along x by grips that hold only u_x (the left one's middle row also u_y)."""
    R = radius_rows * H
    width, grip = 16 * R, 3 * H
    length = 2 * width
    box = dict(shape="rectangle")
    hole = sc.ShapeSpec(shape="circle", center=(length / 2, width / 2), radius=R)

    def held(name, lower, upper, axis, value):
        region = sc.ShapeSpec(**box, lower=lower, upper=upper)
        return sc.MotionSpec(name=name, region=region, kind="displacement",
                             components=(axis,), value=(value,))  # fmt: skip

    middle = (width / 2 - H / 2, width / 2 + H / 2)
    return pf.Scene(
        precision="float64",
        grid=sc.GridSpec(spacing=H, horizon=3 * H),
        body=sc.BodySpec(
            shape="rectangle", lower=(0.0, 0.0), upper=(length, width), subtract=(hole,)
        ),  # fmt: skip
        material=sc.MaterialSpec(youngs_modulus=72e9, fracture_energy=135.0, density=2440.0),
        model=sc.ModelSpec(degradation="elastic"),
        motion=(
            held("fixed", (0.0, 0.0), (grip, width), "x", 0.0),
            held("pin", (0.0, middle[0]), (grip, middle[1]), "y", 0.0),
            held("pulled", (length - grip, 0.0), (length, width), "x", 1e-6 * length),
        ),
        time=sc.TimeSpec(end=1e-6),
    ).build()


@pytest.mark.slow  # verification: grids of 160 x 80 and 320 x 160 nodes, 40 s
def test_a_small_hole_concentrates_the_strain_as_kirsch_says():
    """Kirsch: on the line across the load through a small hole, sigma_xx / sigma = 1 +
    a / 2 + 3 a^2 / 2 and sigma_yy / sigma = 3 a (1 - a) / 2, a = (R / r)^2: at the edge
    eps_xx is 3 sigma / E. Measured on the node next to the edge (half a spacing out),
    by central differences of u_x, against Kirsch at that node's radius."""
    concentration = {}
    for radius_rows in (5, 10):
        setup = _plate_with_a_hole(radius_rows)
        eq = jax.jit(pf.equilibrium)(setup.simulation, setup.state, 1.0)
        assert bool(eq.converged)
        lattice = setup.simulation.lattice
        x, y = lattice.coordinates()
        width = lattice.shape[1] * H
        C = np.asarray(effective_properties(setup.simulation.model, H, 3 * H)["tensor"])
        nominal = (
            float(eq.reactions[2, 0]) / width / (C[0, 0, 0, 0] - C[0, 0, 1, 1] ** 2 / C[1, 1, 1, 1])
        )
        i = lattice.shape[0] // 2  # the column through the centre
        ux = np.asarray(eq.state.u[0])
        strain = (ux[i + 1] - ux[i - 1]) / (x[i + 1] - x[i - 1])
        edge = np.flatnonzero(np.asarray(lattice.material)[i] & (y > width / 2))[0]
        measured = strain[edge] / nominal
        a = (radius_rows / (radius_rows + 0.5)) ** 2  # (R / r)^2 at that node
        nu = -C[0, 0, 1, 1] / C[1, 1, 1, 1]
        kirsch = 1 + a / 2 + 1.5 * a**2 - nu * 1.5 * a * (1 - a)  # (sigma_xx - nu sigma_yy) / sigma
        concentration[radius_rows] = (measured, measured / kirsch - 1)
    # measured 2.567 and 2.760, Kirsch +8.3% and +4.3% (and 2.788, -0.9%, at R = 20 h)
    assert 2.4 < concentration[5][0] < concentration[10][0] < 3.0
    assert 0 < concentration[10][1] < concentration[5][1] < 0.1


@pytest.mark.slow  # the gradient and the value compile apart: 20-40 s
def test_the_implicit_gradient_matches_central_differences():
    setup = _bar(10)

    def observed(theta):
        run = with_factors(setup, {"bond_energy": theta[0], "beta": theta[1]})
        sim = run.simulation
        sim = eqx.tree_at(lambda s: s.motions[2].values, sim, sim.motions[2].values * theta[2])
        eq = pf.equilibrium(sim, run.state, 1.0)
        # the pulled grip's force and the lateral contraction (nonlinear in theta)
        return eq.reactions[2, 0] + 1e13 * jnp.sum(eq.state.u[1] ** 2)

    theta = jnp.ones(3)
    grad = jax.jit(jax.grad(observed))(theta)
    value = jax.jit(observed)
    step = 1e-4
    central = [(value(theta + d) - value(theta - d)) / (2 * step) for d in step * jnp.eye(3)]
    # measured: 4e-9, 2e-8, 9e-8
    np.testing.assert_allclose(grad, np.asarray(central), rtol=1e-6)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(pulled_kind="velocity"), "kind = 'displacement'"),
        (dict(law="time_integrated"), "integrates over time"),
    ],
)
def test_what_a_static_solve_cannot_take_is_refused_in_one_line(kwargs, message):
    setup = _bar(10, **kwargs)
    with pytest.raises(pf.SceneError, match=message):
        pf.quasi_static(setup, [1.0])


def test_load_times_must_increase():
    with pytest.raises(pf.SceneError, match="increasing"):
        pf.quasi_static(_bar(10), [1.0, 0.5])
