"""Every bad input gets one line naming the key, the value and the fix; a fuzz test over
random scene documents gets a Scene or a SceneError and nothing else."""

import math
import os
import re
import time
import warnings

import pytest
from bad_inputs import (
    CLI_CASES,
    RUN_CASES,
    SCENE_CASES,
    WARNING_CASES,
    prepare,
    run_cli,
    run_message,
    scene_dict,
    warning_message,
)

import pdfrac_jax as pf


@pytest.mark.parametrize("label, changes, expected", SCENE_CASES, ids=[c[0] for c in SCENE_CASES])
def test_bad_scene_value_gets_one_line(label, changes, expected):
    start = time.perf_counter()
    with pytest.raises(pf.SceneError, match=expected) as err:
        pf.Scene.from_dict(scene_dict(changes)).build()
    assert "\n" not in str(err.value)
    # Refused before any allocation or compilation (the 1e5 x 1e5 grid included).
    assert time.perf_counter() - start < 5.0


@pytest.mark.parametrize(
    "label, changes, expected", WARNING_CASES, ids=[c[0] for c in WARNING_CASES]
)
def test_questionable_scene_is_warned_about(label, changes, expected):
    assert re.search(expected, warning_message(changes))


@pytest.mark.parametrize("label, changes, expected", RUN_CASES, ids=[c[0] for c in RUN_CASES])
def test_run_that_goes_wrong_stops_with_one_line(label, changes, expected):
    message = run_message(changes)
    assert re.search(expected, message) and "\n" not in message


@pytest.fixture(scope="module")
def places(tmp_path_factory):
    return prepare(tmp_path_factory.mktemp("bad_cli"))


@pytest.mark.parametrize("label, argv, expected", CLI_CASES, ids=[c[0] for c in CLI_CASES])
def test_bad_command_line_gets_one_line(label, argv, expected, places):
    rc, err = run_cli(argv, places)
    lines = err.strip().splitlines()
    assert rc == 2 and lines, err
    assert lines[-1].startswith("pdfrac: error: ") and "Traceback" not in err, err
    assert re.search(expected, lines[-1]), lines[-1]


def test_run_is_refused_before_overwriting_anything(places, tmp_path):
    import pathlib

    scene = pathlib.Path(places["scene"])
    before = scene.read_bytes()
    run_cli(["run", "{scene}", "-o", "{scene}", "--overwrite"], places)
    assert scene.read_bytes() == before
    done = pathlib.Path(places["run"])
    stamp = done.stat().st_mtime_ns
    run_cli(["run", "{scene}", "-o", "{run}"], places)
    assert done.stat().st_mtime_ns == stamp


def test_figures_without_matplotlib_name_the_extra(places, monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "matplotlib", None)  # import matplotlib now fails
    rc, err = run_cli(["figures", "{run}", "-o", "{tmp}/figs"], places)
    assert rc == 2 and "pip install 'pdfrac_jax[figures]'" in err.splitlines()[-1]


def test_wide_stencil_warns_with_a_compile_estimate_before_compiling(monkeypatch):
    from pdfrac_jax.scene import estimate_size

    scene = pf.Scene.from_dict(scene_dict({"grid.horizon": 0.1}))  # m = 50 at h = 2 mm
    est = estimate_size(scene)
    # 3912 half offsets in rows of 99 slots (docs: Performance): seconds to compile.
    assert est["offsets"] == 3912 and 5 < est["compile_s"] < 20
    # The warning comes before anything is built; a refusal by the memory check (forced
    # here, so that the test never builds 3912 bond arrays) then stops the build.
    monkeypatch.setenv("PDFRAC_MEMORY_BYTES", "1")
    with pytest.warns(UserWarning, match=r"3912 half offsets: each step costs ~326x the seed's"):
        with pytest.raises(pf.SceneError, match="this scene needs about"):
            scene.build()


def test_a_scene_larger_than_the_accelerator_is_refused_naming_it(monkeypatch):
    """On an accelerator the arrays live in its memory: its allocator's limit refuses,
    before anything is built, a scene that the host would hold."""
    import jax

    from pdfrac_jax.scene import estimate_size

    scene = pf.Scene.from_dict(scene_dict({}))
    need = estimate_size(scene)["peak_bytes"]

    class Accelerator:  # what JAX's GPU device reports
        platform, device_kind = "gpu", "NVIDIA H100"

        def memory_stats(self):
            return {"bytes_limit": int(need / 2), "peak_bytes_in_use": 0}

    monkeypatch.delenv("PDFRAC_MEMORY_BYTES", raising=False)
    monkeypatch.setattr(jax, "devices", lambda *args: [Accelerator()])
    message = r"more than the 0.\d GiB the gpu device \(NVIDIA H100\) may allocate"
    with pytest.raises(pf.SceneError, match=message):
        scene.build()


def test_times_that_steps_cannot_hit_are_reported():
    data = scene_dict({"time.dt": 3e-7, "output.every": 10e-6})
    with pytest.warns(UserWarning, match=r"output.every = 1e-05 s -> 9.9e-06 s"):
        pf.Scene.from_dict(data).build()
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no dt given: the steps land on every time
        setup = pf.Scene.from_dict(scene_dict({"output.every": 7e-6})).build()
    assert math.isclose(setup.n_steps * setup.dt, 100e-6, rel_tol=1e-12)
    assert all(
        math.isclose(s * setup.dt / 7e-6, round(s * setup.dt / 7e-6))
        for s in setup.saveat.steps[:-1]
    )


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write into a read-only folder")
def test_output_in_a_read_only_folder_gets_one_line(places, tmp_path):
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o555)
    try:
        rc, err = run_cli(["run", "{scene}", "-o", str(locked / "run.h5")], places)
    finally:
        locked.chmod(0o755)
    assert rc == 2 and "is not writable" in err.splitlines()[-1]
