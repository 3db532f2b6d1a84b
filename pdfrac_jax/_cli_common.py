"""What the `pdfrac` subcommands share: precision and the compilation cache."""

import os

import jax


def _enable_precision(scene_arg):
    # float64 scenes need 64-bit JAX, which must be switched on before any array exists.
    from .scene import Scene, load_scene

    scene = scene_arg if isinstance(scene_arg, Scene) else load_scene(scene_arg)
    if scene.precision == "float64":
        jax.config.update("jax_enable_x64", True)
    return scene


def _default_compile_cache() -> str:
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.environ.get("PDFRAC_COMPILE_CACHE", os.path.join(base, "pdfrac_jax", "xla"))


def _enable_compile_cache(path: str) -> None:
    # JAX's persistent cache: a rerun of a scene of the same size and precision loads its
    # compiled steps and frames (~2.5 s on the paper grid) instead of compiling them.
    if path and path != "off":
        jax.config.update("jax_compilation_cache_dir", path)
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
