"""Small builders shared by the tests (float64 unless asked)."""

import os
import signal

import jax.numpy as jnp
import numpy as np

import pdfrac_jax as pf

MU = 27e9  # 3E/8 for E = 72 GPa
GC = 135.0
RHO = 2440.0


def glass_model(
    dtype=jnp.float64, degradation=None, influence=None, potential="exponential", dim=2
):
    """Glass calibrated by the dim-D closed forms (mu = 3E/8 in 2D, 2E/5 in 3D)."""
    influence = influence or pf.LinearInfluence()
    from pdfrac_jax.calibrate import bond_energy_for, bond_stiffness_for, shear_from_youngs

    mu = MU if dim == 2 else shear_from_youngs(72e9, dim)
    C = float(bond_energy_for(GC, influence, dim))
    k = float(bond_stiffness_for(mu, influence, dim))
    if potential == "exponential":
        pot = pf.ExponentialPotential(jnp.asarray(C, dtype), jnp.asarray(k / (2 * C), dtype))
    else:
        pot = pf.ConvexConcavePotential(
            jnp.asarray(k, dtype), jnp.asarray(C, dtype), jnp.asarray(10 * C, dtype)
        )
    return pf.Model(
        potential=pot,
        density=jnp.asarray(RHO, dtype),
        influence=influence,
        degradation=degradation or pf.InstantBreak(3.0),
    )


def plate(nx, ny, h=2e-3, m=3, precracks=(), dtype=jnp.float64, body=None):
    body = body or pf.Rectangle((0.0, 0.0), (nx * h, ny * h))
    return pf.build_lattice(body, h, m * h, precracks, dtype=dtype)


def small_notched_block(thickness, horizon_ratio=3.0) -> dict:
    """`notched_block` cut to 24 x 20 x (thickness / 2 mm) nodes, its notch and pulled
    bands with it, the pull 1.4x: bonds break within 40 us (a scene dict)."""
    d = pf.load_scene("notched_block").to_dict()
    d["body"]["upper"] = [0.048, 0.04, thickness]
    d["grid"]["horizon"] = horizon_ratio * d["grid"]["spacing"]
    d["precrack"][0].update(lower=[0.0, 0.02, 0.0], upper=[0.016, 0.02, thickness])
    d["load"][0]["region"].update(lower=[0.0, 0.034, 0.0], upper=[0.048, 0.04, thickness])
    d["load"][1]["region"].update(upper=[0.048, 0.006, thickness])
    for load in d["load"]:
        load["force"][1] *= 1.4
    return d


def simulation(lattice, model, dt=None, loads=(), track_energy=True):
    dt = float(pf.stable_time_step(model, lattice)) * 0.9 if dt is None else dt
    return pf.Simulation(
        model, lattice, loads, jnp.asarray(dt, lattice.spacing.dtype), track_energy=track_energy
    )


def random_field(lattice, scale, seed=0):
    rng = np.random.default_rng(seed)
    return jnp.asarray(
        scale * rng.standard_normal((lattice.dim,) + lattice.shape), lattice.spacing.dtype
    )


def forces(sim, state_or_u):
    u = state_or_u
    lat, model = sim.lattice, sim.model
    st = pf.initial_state(sim, u)
    r = pf.physics.bond_r(lat, st.u)
    from pdfrac_jax.physics import bond_gamma

    gamma = bond_gamma(model, lat, st.intact, st.history)
    return pf.physics.force_density(model, lat, r, gamma), st


def pdfrac_command(*args, cache: str) -> list[str]:
    """A quiet `pdfrac` command line in a child interpreter, with its own compile cache."""
    import sys

    return [sys.executable, "-m", "pdfrac_jax", *args, "-q", "--compile-cache", cache]


def h5_datasets(path, skip=("restart",)) -> dict:
    """Every dataset of an HDF5 file by name, but those under `skip`."""
    import h5py

    out = {}
    with h5py.File(path, "r") as f:

        def visit(name, obj):
            if isinstance(obj, h5py.Dataset) and not name.startswith(skip):
                out[name] = obj[()]

        f.visititems(visit)
    return out


def assert_same_datasets(a, b) -> None:
    """Two HDF5 files hold the same datasets (restart points aside), bit for bit (text
    compared as strings: an object array's bytes are pointers)."""
    da, db = h5_datasets(a), h5_datasets(b)
    assert sorted(da) == sorted(db)
    for name in da:
        x, y = np.asarray(da[name]), np.asarray(db[name])
        assert x.dtype == y.dtype and x.shape == y.shape, name
        if x.dtype.kind == "O":
            assert x.tolist() == y.tolist(), f"{name} differs"
        else:
            assert x.tobytes() == y.tobytes(), f"{name} differs"


def wait_for(path, timeout: float = 60.0) -> None:
    """Wait until a child process has made `path`."""
    import os
    import time

    end = time.monotonic() + timeout
    while not os.path.exists(path):
        assert time.monotonic() < end, f"{path} never appeared"
        time.sleep(0.02)


def sigint_at_frame(n: int):
    """An `on_frame` callback that sends this process SIGINT at the n-th frame written
    (a user's Ctrl-C in the middle of a run)."""
    seen = {"frames": 0}

    def on_frame(t, frame):
        seen["frames"] += 1
        if seen["frames"] == n:
            os.kill(os.getpid(), signal.SIGINT)

    return on_frame
