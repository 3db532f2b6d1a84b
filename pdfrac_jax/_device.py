"""The device a run computes on, the memory it may use and the memory it used (B): the
size check's limit and the benches' figures, on a CPU and on an accelerator alike."""

import resource

import jax


def device_description() -> str:
    """'1 x cpu (cpu), jax 0.10.2': the devices JAX computes on, for a bench's header."""
    devices = jax.devices()
    first = devices[0]
    return f"{len(devices)} x {first.platform} ({first.device_kind}), jax {jax.__version__}"


def _allocator_stats() -> dict | None:
    """The default device's allocator statistics, or None where it keeps none (JAX's CPU
    device: the arrays are the process's memory)."""
    stats = jax.devices()[0].memory_stats()
    return stats if stats and "bytes_limit" in stats else None


def device_memory_limit() -> tuple[int, str] | None:
    """(bytes, which device) an accelerator's allocator may hand out (on a GPU about 75%
    of its memory, JAX's preallocation), or None on the CPU."""
    stats = _allocator_stats()
    if stats is None:
        return None
    first = jax.devices()[0]
    return int(stats["bytes_limit"]), f"{first.platform} device ({first.device_kind})"


def peak_memory() -> tuple[int, str]:
    """(bytes, what they are): the default device's peak allocation where its allocator
    keeps statistics (an accelerator), else the process's peak resident set (the CPU,
    where Python, JAX, compiling and the arrays share it)."""
    stats = _allocator_stats()
    if stats is not None and "peak_bytes_in_use" in stats:
        return int(stats["peak_bytes_in_use"]), "device peak"
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024, "peak RSS"
