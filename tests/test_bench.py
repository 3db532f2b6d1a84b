"""The benchmark's NumPy baseline computes the same step as the solver."""

import numpy as np
import pytest

import pdfrac_jax as pf
from pdfrac_jax.bench import (
    NumpyStepper,
    bench_bond_counts,
    bench_stencil,
    measure_step,
    paper_like_scene,
)


def test_numpy_baseline_matches_the_solver_over_steps():
    sim = paper_like_scene(60, 30, "float64").build().simulation
    st = pf.advance(sim, pf.initial_state(sim), 40)
    ref = NumpyStepper(sim)
    carry = [
        np.asarray(st.u),
        np.asarray(st.v),
        np.asarray(st.a),
        np.asarray(st.intact),
        float(st.external_work),
        float(st.damage_energy),
    ]
    for _ in range(5):
        carry = list(ref.step(*carry))
    out = pf.advance(sim, st, 5)
    np.testing.assert_allclose(
        carry[0], np.asarray(out.u), rtol=1e-10, atol=1e-12 * np.abs(carry[0]).max()
    )
    assert np.array_equal(carry[3], np.asarray(out.intact))
    assert carry[4] == pytest.approx(float(out.external_work), rel=1e-9)


def test_bench_row():
    row = measure_step("30k", "float32", steps=5, repeats=1, numpy_steps=1)
    assert row["nodes"] == 240 * 120 and row["bonds"] > 12 * 240 * 120 * 0.9
    assert row["force_diff"] < 1e-4  # float32 solver vs float64 NumPy
    assert row["ms_per_step"] > 0 and row["speedup"] > 1
    assert row["bytes_per_node"] < 80


def test_chunk_sweep_rows():
    from pdfrac_jax.bench import bench_chunks

    lines = []
    rows = bench_chunks(chunks=(5,), grid="30k", total_steps=10, repeats=1, out=lines.append)
    assert [r["mode"] for r in rows] == ["plain", "donated"]
    assert all(r["ms_per_step"] > 0 for r in rows) and len(lines) == 3


@pytest.mark.slow
def test_paper_run_rows():
    from pdfrac_jax.bench import bench_paper_run

    lines = []
    rows = bench_paper_run(repeats=1, out=lines.append)
    # every 5 us; every 50 us; every 5 us with a restart point at every chunk boundary
    assert [r["frames"] for r in rows] == [181, 19, 181]
    assert all(0 < r["compile_s"] < r["solve_s"] < r["command_s"] for r in rows)
    assert len(lines) == 4


def test_precision_ratio():
    from pdfrac_jax.bench import precision_ratio

    r = precision_ratio("30k", steps=3, rounds=2)
    assert r["float32_ms"] > 0 and r["float64_ms"] > 0 and r["ratio"] > 0.5


def test_sweep_bench_rows():
    from pdfrac_jax.bench import bench_sweep

    rows = bench_sweep(scenes=("small",), sizes=(2,), steps=2, repeats=1)
    assert len(rows) == 1 and rows[0]["n"] == 2
    assert rows[0]["single_ms"] > 0 and rows[0]["batch_ms"] > 0


def test_stencil_bench_row():
    import io

    stream = io.StringIO()
    (row,) = bench_stencil(cases=((2, 5.0),), steps=2, stream=stream)
    # 34 half offsets: the step on stacks of offsets (rows from 50; the energies from 25)
    assert row["offsets"] == 34 and not row["rows"] and row["nodes"] == 480 * 240
    assert row["compile_s"] > 0 and row["ms"] > 0 and row["ns_per_bond"] > 0
    # the child's device and its peak memory (on the CPU its resident set: at least the
    # bond state, 34 x 115 k bonds of 1 + 4 bytes, and less than the machine)
    first, header, line = stream.getvalue().splitlines()
    assert first.startswith("on 1 x cpu (cpu), jax ") and first.endswith("child's peak RSS")
    assert row["peak_kind"] == "peak RSS" and 34 * 480 * 240 * 5 < row["peak_bytes"] < 2**34
    assert header.split()[-2:] == ["peak", "MiB"]
    assert int(line.split()[-1]) == round(row["peak_bytes"] / 2**20)


def test_bond_count_bench_pairs_a_2d_and_a_3d_grid():
    import io

    stream = io.StringIO()
    (row,) = bench_bond_counts(pairs=(((40, 20), (8, 8, 8)),), rounds=1, steps=2, stream=stream)
    two, three = row["bonds"]
    assert 0.8 * 40 * 20 * 12 < two < 40 * 20 * 12 and 0.5 * 8**3 * 46 < three < 8**3 * 46
    assert row["ratio"] == row["ns_per_bond"][1] / row["ns_per_bond"][0] > 0
    assert "3D / 2D" in stream.getvalue().splitlines()[-1]
    assert stream.getvalue().startswith("on 1 x cpu (cpu)")
