"""Device meshes: the devices a run or a sweep is split over."""

import jax
import numpy as np
from jax.sharding import Mesh

from .._errors import SceneError


def device_list(devices) -> list:
    """`devices` as a list of jax devices: a count (the first N) or a list (default all)."""
    if devices is None:
        return list(jax.devices())
    if isinstance(devices, int | np.integer) and not isinstance(devices, bool):
        available = jax.devices()
        if not 1 <= devices <= len(available):
            raise SceneError(
                f"devices = {devices}, but JAX sees {len(available)} {available[0].platform} "
                f"device(s); on CPU set XLA_FLAGS=--xla_force_host_platform_device_count="
                f"{devices} before JAX starts (the environment of the process)."
            )
        return list(available[:devices])
    return list(devices)


def make_mesh(devices, axis: str) -> Mesh | None:
    """A one-axis mesh named `axis` over `devices`, or None for a single device."""
    devices = device_list(devices)
    return Mesh(np.asarray(devices), (axis,)) if len(devices) > 1 else None
