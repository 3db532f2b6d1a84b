"""`pdfrac bench --stencil`: compile time and step time as the stencil grows, in 2D and 3D.

One child process per row (a cold compile, no persistent cache): the paper-like plate
(480 x 240 nodes) at eps = m h, and a 3D block of 48^3 nodes (110 k, as the plate's
115 k) with the same glass, float32, no loads, a small random initial displacement.
`compile_s` is the first call of `steps` steps less a steady call; the path says whether
the step's bond pass ran unrolled per half offset or as the scan over rows
(`pdfrac_jax._rows`).

`pdfrac bench --bond-counts`: a 2D and a 3D grid of about the same number of bonds, m = 3,
in alternation (the same child, one grid each), and the 3D bond's cost over the 2D's.

Both name the device their children computed on (this process never touches it: on a GPU
JAX's first process would take three quarters of its memory), and `--stencil` each
child's peak memory: the allocator's peak on an accelerator, the resident set on the CPU.
"""

import statistics

from .._child import run_child

_CHILD = r"""
import json, sys, time
import jax, jax.numpy as jnp, numpy as np
import pdfrac_jax as pf
from pdfrac_jax.bench import paper_like_scene
dim, m, steps = int(sys.argv[1]), float(sys.argv[2]), int(sys.argv[3])
shape = tuple(int(n) for n in sys.argv[4].split("x")) if len(sys.argv) > 4 else None
h = 2e-3
if dim == 2:
    d = paper_like_scene(*(shape or (480, 240)), "float32").to_dict()
    d["grid"]["horizon"] = m * h
    d["time"].pop("dt")
    sim = pf.Scene.from_dict(d).build().simulation
else:
    lattice = pf.Lattice.create(np.ones(shape or (48,) * 3, bool), h, m * h, dtype=jnp.float32)
    J = pf.LinearInfluence()
    C = float(pf.calibrate.bond_energy_for(135.0, J, 3))  # glass: Gc 135 J/m^2, E 72 GPa
    beta = float(pf.calibrate.bond_stiffness_for(72e9 / 2.5, J, 3)) / (2 * C)
    rho = 2440.0
    model = pf.Model(pf.ExponentialPotential(C, beta), rho)
    dt = 0.5 * float(pf.stable_time_step(model, lattice))
    sim = pf.Simulation(model, lattice, (), jnp.asarray(dt, jnp.float32))
u0 = 1e-7 * np.random.default_rng(0).standard_normal((dim,) + sim.lattice.shape)
state = pf.initial_state(sim, u0.astype(np.float32))
t0 = time.perf_counter()
state = jax.block_until_ready(pf.advance(sim, state, steps))
first = time.perf_counter() - t0
times = []
for _ in range(3):
    t0 = time.perf_counter()
    state = jax.block_until_ready(pf.advance(sim, state, steps))
    times.append(time.perf_counter() - t0)
steady = float(np.median(times))
bonds = int(np.asarray(sim.lattice.intact0).sum())
try:
    from pdfrac_jax._rows import step_on_rows as on_rows
except ImportError:  # a version before the step's own threshold, or before the rows
    try:
        from pdfrac_jax._rows import uses_rows as on_rows
    except ImportError:
        on_rows = lambda lattice: False
rows = on_rows(sim.lattice)
try:
    from pdfrac_jax._device import device_description, peak_memory
except ImportError:  # a version before them: the CPU's figures
    import resource
    device = f"{jax.devices()[0].platform}, jax {jax.__version__}"
    peak, peak_kind = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024, "peak RSS"
else:
    device, (peak, peak_kind) = device_description(), peak_memory()
print("RESULT " + json.dumps(dict(
    dim=dim, m=m, offsets=len(sim.lattice.offsets), nodes=sim.lattice.n_nodes, bonds=bonds,
    compile_s=first - steady, ms=1e3 * steady / steps, ns_per_bond=1e9 * steady / steps / bonds,
    rows=rows, device=device, peak_bytes=peak, peak_kind=peak_kind)))
"""

CASES = ((2, 3.0), (2, 4.0), (2, 5.0), (2, 6.0), (2, 8.0), (2, 10.0), (3, 2.0), (3, 3.0))
CASES_3D_LARGE = ((3, 4.0), (3, 5.0))


def bench_stencil(cases=CASES + CASES_3D_LARGE, steps=10, stream=None) -> list[dict]:
    """Rows {dim, m, offsets, nodes, bonds, compile_s, ms, ns_per_bond, rows, device,
    peak_bytes, peak_kind}, one child process each (float32). The peak is the child's
    device allocation on an accelerator, its resident set on the CPU (Python, JAX and
    compiling included)."""

    def out(line):
        print(line, file=stream, flush=True)

    rows = []
    for dim, m in cases:
        row = run_child(_CHILD, (dim, m, steps), what=f"bench --stencil {dim}D m = {m}")
        if not rows:  # the children's device: this process leaves the accelerator to them
            out(f"on {row['device']}; peak: the child's {row['peak_kind']}")
            out(
                f"{'dim':>3s} {'m':>5s} {'offsets':>7s} {'nodes':>8s} {'path':>8s} "
                f"{'compile s':>9s} {'ms/step':>9s} {'ns/bond':>8s} {'peak MiB':>9s}"
            )
        rows.append(row)
        path = "rows" if row["rows"] else "unrolled"
        out(
            f"{dim:3d} {m:5.1f} {row['offsets']:7d} {row['nodes']:8d} {path:>8s} "
            f"{row['compile_s']:9.2f} {row['ms']:9.2f} {row['ns_per_bond']:8.2f} "
            f"{row['peak_bytes'] / 2**20:9.0f}"
        )
    return rows


#: (2D grid, 3D grid) of about equal bond counts at m = 3: 1.37 M, 4.77 M and 44 M bonds.
BOND_COUNT_PAIRS = (
    ((480, 240), (32, 32, 32)),
    ((894, 447), (48, 48, 48)),
    ((2720, 1360), (100,) * 3),
)


def bench_bond_counts(pairs=BOND_COUNT_PAIRS, m=3.0, rounds=3, steps=20, stream=None) -> list:
    """Per pair of grids: ns a bond in 2D and 3D (medians) and the 3D / 2D ratio, the
    median of the rounds' ratios (each round runs the 2D grid, then the 3D one)."""

    def out(line):
        print(line, file=stream, flush=True)

    runs = [[] for _ in pairs]  # per pair, per round: (2D child's row, 3D child's row)
    for i in range(rounds):
        for grids, pair_runs in zip(pairs, runs, strict=True):
            names = ["x".join(map(str, g)) for g in grids]
            two, three = (
                run_child(_CHILD, (len(g), m, steps, name), what=f"{name} m = {m}")
                for g, name in zip(grids, names, strict=True)
            )
            if i == 0 and not pair_runs:
                out(f"on {two['device']}")
            pair_runs.append((two, three))
            out(
                f"round {i}: {names[0]} {two['bonds'] / 1e6:.2f} M bonds "
                f"{two['ns_per_bond']:.2f} ns | {names[1]} "
                f"{three['bonds'] / 1e6:.2f} M {three['ns_per_bond']:.2f} ns"
            )
    med = statistics.median
    rows = []
    for grids, pair_runs in zip(pairs, runs, strict=True):
        ratios = [b["ns_per_bond"] / a["ns_per_bond"] for a, b in pair_runs]
        row = dict(
            grids=grids,
            bonds=tuple(r["bonds"] for r in pair_runs[0]),
            ns_per_bond=tuple(med(r[j]["ns_per_bond"] for r in pair_runs) for j in (0, 1)),
            ratio=med(ratios),
            ratios=ratios,
        )
        rows.append(row)
        out(
            f"{row['bonds'][0] / 1e6:.2f} M bonds: 2D {row['ns_per_bond'][0]:.2f} ns, 3D "
            f"{row['ns_per_bond'][1]:.2f} ns a bond; 3D / 2D {row['ratio']:.2f} (median of "
            f"{rounds} rounds, {min(ratios):.2f}-{max(ratios):.2f})"
        )
    return rows
