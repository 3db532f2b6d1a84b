import atexit
import os
import shutil
import tempfile

import jax
import pytest

# One persistent XLA compilation cache for the whole suite, fresh at every session: the
# subprocesses (the command line, the documentation's code blocks) compile
# the small scene's programs once between them instead of once each. The user's own
# cache (~/.cache/pdfrac_jax) is left alone.
_SUITE_CACHE = tempfile.mkdtemp(prefix="pdfrac-suite-xla-")
atexit.register(shutil.rmtree, _SUITE_CACHE, ignore_errors=True)
os.environ["PDFRAC_COMPILE_CACHE"] = _SUITE_CACHE


@pytest.fixture(scope="session")
def suite_cache_env():
    """Environment variables that give a plain `python` child the suite's cache."""
    return {
        "JAX_COMPILATION_CACHE_DIR": _SUITE_CACHE,
        "JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS": "0",
    }


# Tests run in 64-bit where they compare against analytic results, and with strict
# dtype promotion so that an accidental float32/float64 mix fails loudly.
jax.config.update("jax_enable_x64", True)
jax.config.update("jax_numpy_dtype_promotion", "strict")
# The tests use that cache too: within a process, tests that build the same programs
# (the small scene's step, the static solver on one bar) compile them once. Each xdist
# worker makes its own folder (one shared by both workers measured 6% slower on four
# test files, two runs in alternation), so a program both workers need compiles twice.
jax.config.update("jax_compilation_cache_dir", _SUITE_CACHE)
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)


@pytest.fixture
def glass():
    """Standard-convention glass of the seed (E = 72 GPa, Gc = 135 J/m^2, rho = 2440)."""
    return dict(youngs_modulus=72e9, fracture_energy=135.0, density=2440.0)
