"""The step benchmark (`pdfrac bench`): the JAX step against the NumPy baseline, per grid
and precision, and the scan chunk-length sweep."""

import resource
import time

import jax
import numpy as np

GRIDS = {"30k": (240, 120), "115k": (480, 240), "460k": (960, 480)}


def paper_like_scene(nx: int, ny: int, precision: str):
    """The paper's plate (h = 2 mm, eps = 3h, dt = 5e-7 s) resized to nx x ny nodes."""
    from ..scene import Scene, load_scene

    h = 2e-3
    d = load_scene("paper_branching").to_dict()
    W, H = nx * h, ny * h
    d["body"] = {"shape": "rectangle", "lower": [0.0, 0.0], "upper": [W, H]}
    d["precrack"] = [{"start": [0.0, H / 2], "end": [W / 4, H / 2]}]
    d["load"][0]["region"] = {
        "shape": "rectangle",
        "lower": [0.0, H - 3 * h - 1e-9],
        "upper": [W, H],
    }
    d["load"][1]["region"] = {"shape": "rectangle", "lower": [0.0, 0.0], "upper": [W, 3 * h]}
    d["precision"] = precision
    d["time"] = {"end": 900e-6, "dt": 5e-7}
    return Scene.from_dict(d)


class NumpyStepper:
    """The same velocity-Verlet step with instant breaking, in plain NumPy (the baseline)."""

    def __init__(self, sim):
        lat, model = sim.lattice, sim.model
        self.offsets = lat.offsets
        self.p = lat.halo
        self.shape = lat.shape
        self.dt = float(sim.dt)
        self.rho = float(model.density)
        self.C = float(model.potential.C)
        self.beta = float(model.potential.beta)
        self.r_break = float(model.degradation.break_ratio) * float(model.potential.critical_r)
        L = np.asarray(lat.bond_lengths(), dtype=np.float64)
        from .._model import kernel, pair_energy_weight

        V = float(lat.node_volume())
        self.L = L
        self.e = lat.unit_vectors
        self.coef = 2.0 * np.asarray(kernel(model, lat)) * V / np.sqrt(L)
        self.w = np.asarray(pair_energy_weight(model, lat))
        self.material = np.asarray(lat.material)
        self.b = sum(np.asarray(load.field) for load in sim.loads)
        self.V = V

    def _window(self, o):
        p = self.p
        return tuple(slice(p + c, p + c + n) for c, n in zip(o, self.shape, strict=True))

    def forces(self, u, intact):
        U = np.pad(u, ((0, 0), (self.p, self.p), (self.p, self.p)))
        F = np.zeros_like(U)
        new = np.empty_like(intact)
        r_all = []
        for k, o in enumerate(self.offsets):
            win = self._window(o)
            du = U[(slice(None),) + win] - u
            r = (self.e[k, 0] * du[0] + self.e[k, 1] * du[1]) / np.sqrt(self.L[k])
            ok = intact[k] & (r <= self.r_break)
            new[k] = ok
            mag = np.where(
                ok, self.coef[k] * 2 * self.C * self.beta * r * np.exp(-self.beta * r * r), 0.0
            )
            fx, fy = self.e[k, 0] * mag, self.e[k, 1] * mag
            centre = (slice(None),) + self._window((0, 0))
            F[centre] += np.stack([fx, fy])
            F[(slice(None),) + win] -= np.stack([fx, fy])
            r_all.append(r)
        return F[(slice(None),) + self._window((0, 0))], new, r_all

    def step(self, u, v, a, intact, work, damage):
        dt = self.dt
        v_half = v + 0.5 * dt * a
        du = dt * v_half
        u = u + du
        f, new, r = self.forces(u, intact)
        g = [self.C * (1 - np.exp(-self.beta * rk * rk)) for rk in r]
        damage += sum(self.w[k] * np.sum((intact[k] & ~new[k]) * g[k]) for k in range(len(r)))
        a = np.where(self.material, (f + self.b) / self.rho, 0.0)
        v = v_half + 0.5 * dt * a
        work += self.V * np.sum(self.b * du)
        return u, v, a, new, work, damage


def _median_time(fn, repeats):
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def measure_step(name, precision, steps=50, repeats=5, numpy_steps=3) -> dict:
    """One row of `pdfrac bench`: the full step on grid `name` (a GRIDS key) in `precision`."""
    from .._driver import compute_frame
    from .._initial import initial_state
    from .._model import bond_gamma, bond_r, force_density
    from .._stepper import advance

    nx, ny = GRIDS[name]
    sim = paper_like_scene(nx, ny, precision).build().simulation
    state = initial_state(sim)
    n_bonds = int(np.sum(np.asarray(state.intact)))
    t0 = time.perf_counter()
    state = jax.block_until_ready(advance(sim, state, steps))
    compile_s = time.perf_counter() - t0
    holder = [state]

    def run():
        holder[0] = jax.block_until_ready(advance(sim, holder[0], steps))

    per_step = _median_time(run, repeats) / steps
    state = holder[0]
    fields = ("u", "damage", "W", "Z")
    jax.device_get(compute_frame(sim, state, fields, energies=True))

    def frame():
        return jax.device_get(compute_frame(sim, state, fields, energies=True))

    frame_s = _median_time(frame, repeats)
    state_bytes = sum(x.nbytes for x in jax.tree_util.tree_leaves(state))
    static_bytes = sum(x.nbytes for x in jax.tree_util.tree_leaves(sim))
    # NumPy baseline on the same state; forces compared on that state.
    ref = NumpyStepper(sim)
    u = np.asarray(state.u, np.float64)
    v = np.asarray(state.v, np.float64)
    a = np.asarray(state.a, np.float64)
    intact = np.asarray(state.intact)
    f_np, _, _ = ref.forces(u, intact)
    gamma = bond_gamma(sim.model, sim.lattice, state.intact, state.history)
    f_jax = np.asarray(
        force_density(sim.model, sim.lattice, bond_r(sim.lattice, state.u), gamma),
        np.float64,
    )
    df = float(np.max(np.abs(f_np - f_jax)) / max(np.max(np.abs(f_np)), 1e-300))
    carry = [u, v, a, intact, 0.0, 0.0]

    def run_numpy():
        carry[:] = ref.step(*carry)

    numpy_s = _median_time(run_numpy, numpy_steps)
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    row = dict(
        grid=name,
        precision=precision,
        nodes=sim.lattice.n_nodes,
        bonds=n_bonds,
        compile_s=compile_s,
        ms_per_step=1e3 * per_step,
        mbond_per_s=n_bonds / per_step / 1e6,
        bytes_per_node=state_bytes / sim.lattice.n_nodes,
        bytes_per_node_with_static=(state_bytes + static_bytes) / sim.lattice.n_nodes,
        frame_ms=1e3 * frame_s,
        numpy_ms=1e3 * numpy_s,
        speedup=numpy_s / per_step,
        force_diff=df,
        peak_rss_mb=rss,
    )
    return row


def bench(
    grids=("30k", "115k", "460k"),
    precisions=("float32", "float64"),
    steps: int = 50,
    repeats: int = 5,
    numpy_steps: int = 3,
    out=print,
):
    """Run the benchmark and print one row per (grid, precision); returns the rows."""

    jax.config.update("jax_enable_x64", True)  # float32 runs stay float32 (explicit dtypes)
    rows = []
    out(
        f"pdfrac bench: {steps}-step scan chunks, median of {repeats}; NumPy baseline "
        f"{numpy_steps} steps; jax {jax.__version__} on {jax.devices()[0].platform}"
    )
    out(
        f"{'grid':>6} {'prec':>8} {'nodes':>8} {'bonds':>9} {'compile s':>10} {'ms/step':>9} "
        f"{'Mbond/s':>9} {'B/node':>7} {'+static':>8} {'frame ms':>9} {'numpy ms':>9} "
        f"{'speedup':>8} {'max |df|/|f|':>13} {'peak RSS MB':>12}"
    )
    for name in grids:
        for precision in precisions:
            row = measure_step(name, precision, steps, repeats, numpy_steps)
            n_bonds, compile_s, df, rss = (
                row[k] for k in ("bonds", "compile_s", "force_diff", "peak_rss_mb")
            )
            rows.append(row)
            out(
                f"{name:>6} {precision:>8} {row['nodes']:>8} {n_bonds:>9} {compile_s:>10.2f} "
                f"{row['ms_per_step']:>9.2f} {row['mbond_per_s']:>9.0f} "
                f"{row['bytes_per_node']:>7.1f} {row['bytes_per_node_with_static']:>8.1f} "
                f"{row['frame_ms']:>9.2f} {row['numpy_ms']:>9.1f} {row['speedup']:>8.1f} "
                f"{df:>13.2e} {rss:>12.0f}"
            )
    if {"float32", "float64"} <= set(precisions):
        out("float64 / float32, both steps timed in alternation (robust to a noisy machine):")
        for name in grids:
            ratio = precision_ratio(name, steps, rounds=3 * repeats)
            out(
                f"{name:>6}  median per-round ratio {ratio['ratio']:.2f}  (medians "
                f"{ratio['float32_ms']:.2f} / {ratio['float64_ms']:.2f} ms/step)"
            )
    return rows


def precision_ratio(grid: str, steps: int = 50, rounds: int = 15) -> dict:
    """float64 / float32 time per step, the two compiled steps run in alternation.

    On a shared machine the load changes between two separate timings; alternating
    50-step chunks of both precisions, `rounds` times, and taking the median of the
    per-round ratios keeps the comparison fair.
    """
    from .._initial import initial_state
    from .._stepper import advance

    states = {}
    for precision in ("float32", "float64"):
        sim = paper_like_scene(*GRIDS[grid], precision).build().simulation
        states[precision] = (sim, jax.block_until_ready(advance(sim, initial_state(sim), steps)))
    times = {precision: [] for precision in states}
    for _ in range(rounds):
        for precision, (sim, state) in states.items():
            t0 = time.perf_counter()
            state = jax.block_until_ready(advance(sim, state, steps))
            times[precision].append((time.perf_counter() - t0) / steps)
            states[precision] = (sim, state)
    ratios = np.asarray(times["float64"]) / np.asarray(times["float32"])
    return dict(
        grid=grid,
        ratio=float(np.median(ratios)),
        float32_ms=1e3 * float(np.median(times["float32"])),
        float64_ms=1e3 * float(np.median(times["float64"])),
    )


def bench_chunks(
    chunks=(10, 50, 100, 300),
    grid: str = "115k",
    precision: str = "float32",
    total_steps: int = 600,
    repeats: int = 3,
    out=print,
):
    """ms/step against the scan chunk length, with and without donating the state's buffers."""
    from .._initial import initial_state
    from .._stepper import advance, advance_donated

    if precision == "float64":
        jax.config.update("jax_enable_x64", True)
    sim = paper_like_scene(*GRIDS[grid], precision).build().simulation
    start = advance(sim, initial_state(sim), 20)
    rows = []
    out(
        f"chunk sweep on {grid} {precision}: {total_steps} steps per measurement, median of "
        f"{repeats}"
    )
    for chunk in chunks:
        for name, fn in (("plain", advance), ("donated", advance_donated)):
            holder = [jax.tree_util.tree_map(lambda x: x.copy(), start)]
            holder[0] = jax.block_until_ready(fn(sim, holder[0], chunk))  # compile
            calls = max(1, total_steps // chunk)

            def run(fn=fn, holder=holder, chunk=chunk, calls=calls):
                for _ in range(calls):
                    holder[0] = fn(sim, holder[0], chunk)
                jax.block_until_ready(holder[0])

            ms = 1e3 * _median_time(run, repeats) / (calls * chunk)
            rows.append(dict(chunk=chunk, mode=name, ms_per_step=ms))
            out(f"  chunk {chunk:4d} {name:8s} {ms:6.2f} ms/step")
    return rows
