"""A sweep's cost before it runs: batches, memory and a timed batch (`pdfrac info --vary`)."""

import time as _time

import jax

from ._members import Sweep, _member_bytes, batch_size_for, n_batches
from ._programs import _place, batch_advance, member_mesh


def describe_sweep(
    sweep: Sweep, *, batch_size: int | None = None, devices=None, timing_steps: int = 20
) -> dict:
    """A sweep's batches, memory and (timing_steps > 0) time, before running it.

    Returns:
        A dict: n_members, varied (the arrays that differ between members), batch_size,
        n_batches, devices, member_bytes and batch_bytes (estimated peak, B), n_steps,
        dt (s); with timing: compile_s and member_ms_per_step of one batch over
        timing_steps steps, and estimated_s for the whole sweep.
    """
    from ..scene._size import BASE_BYTES

    template = sweep.template
    n = sweep.n_members
    mesh = member_mesh(devices) if devices is not None else None
    n_dev = 1 if mesh is None else mesh.devices.size
    member_bytes = _member_bytes(template)
    size = batch_size or batch_size_for(member_bytes, n, n_dev)
    paths = jax.tree_util.tree_flatten_with_path(sweep.varied)[0]
    varied = [jax.tree_util.keystr(p).lstrip(".") for p, _ in paths]
    out = dict(
        n_members=n,
        varied=varied,
        batch_size=size,
        n_batches=n_batches(n, size),
        devices=n_dev,
        member_bytes=member_bytes,
        batch_bytes=BASE_BYTES + size * member_bytes,
        n_steps=template.n_steps,
        dt=template.dt,
    )
    if timing_steps > 0:
        varied_b, states = sweep.batch(0, min(size, n))
        varied_b, shared, states = _place(mesh, varied_b, sweep.shared, states)
        t0 = _time.perf_counter()
        states = jax.block_until_ready(batch_advance(varied_b, shared, states, timing_steps))
        out["compile_s"] = _time.perf_counter() - t0
        t0 = _time.perf_counter()
        jax.block_until_ready(batch_advance(varied_b, shared, states, timing_steps))
        per = (_time.perf_counter() - t0) / (timing_steps * min(size, n))
        out["member_ms_per_step"] = 1e3 * per
        out["estimated_s"] = per * n * template.n_steps + out["compile_s"]
    return out
