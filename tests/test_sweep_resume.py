"""Sweeps through the runs' chunk loop: killed at random moments or stopped by a signal,
a sweep resumes from its restart point and ends bit-identical to an uninterrupted one."""

import os
import random
import signal
import subprocess
import time

import h5py
import numpy as np
import pytest
from helpers import assert_same_datasets, pdfrac_command, wait_for

import pdfrac_jax as pf
from pdfrac_jax.scene import builtin_scene_text

# Three members of the small plate in batches of two (a finished batch and one in
# progress at most kills), 2100 steps each: a few seconds of stepping.
LONG = builtin_scene_text("small").replace("end = 100e-6", "end = 1000e-6")
VARY = ["--vary", "load.0.force.1=0.5e9,0.55e9,0.6e9", "--batch", "2"]


def _assert_identical(a, b):
    assert_same_datasets(a, b)
    assert open(a.with_suffix(".csv")).read() == open(b.with_suffix(".csv")).read()


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The uninterrupted sweep, run the way the CLI runs (float32, no x64)."""
    tmp = tmp_path_factory.mktemp("sweep_resume")
    scene = tmp / "long.toml"
    scene.write_text(LONG)
    cache = str(tmp / "xla")
    ref = tmp / "reference.h5"
    command = pdfrac_command("sweep", str(scene), *VARY, "-o", str(ref), cache=cache)
    subprocess.run(command, check=True, capture_output=True)
    return dict(scene=scene, cache=cache, reference=ref)


@pytest.mark.slow  # the run file's kill test (tests/test_runfile.py) is the default one
def test_kill_at_random_moments_then_resume_is_bit_identical(reference, tmp_path):
    rng = random.Random(int(os.environ.get("PDFRAC_KILL_SEED", "5")))
    kills = int(os.environ.get("PDFRAC_KILLS", "3"))
    out = tmp_path / "killed.h5"
    cache = reference["cache"]
    start = pdfrac_command("sweep", str(reference["scene"]), *VARY, "-o", str(out), cache=cache)
    again = pdfrac_command("sweep", "--resume", str(out), "--restart-every", "0", cache=cache)
    completed, delays, left = False, [], []
    for attempt in range(kills + 1):
        fresh = attempt == 0 or not out.exists()
        command = start + ["--restart-every", "0", "--overwrite"] if fresh else again
        proc = subprocess.Popen(command, stderr=subprocess.PIPE, text=True)
        if attempt < kills:
            wait_for(out)
            delay = rng.uniform(0.5, 3.0) if attempt == 0 else rng.uniform(2.0, 5.0)
            delays.append(round(delay, 3))
            time.sleep(delay)
            proc.send_signal(signal.SIGKILL)
        _, err = proc.communicate(timeout=300)
        if proc.returncode == 0:
            completed = True
            break
        assert proc.returncode == -signal.SIGKILL, err
        data = pf.read_sweep(str(out))  # what a kill leaves is readable
        if data.completed:
            completed = True
            break
        left.append([s for s in data.status])
        with h5py.File(out, "r") as f:
            point = f["restart/slot_rows"][:] if "restart" in f else None
        left[-1].append(None if point is None else point.tolist())
    if not completed:
        subprocess.run(again, check=True, capture_output=True)
    print(f"kill delays (s): {delays}; member status and restart slots after each: {left}")
    # A kill landed mid-sweep: after a restart point, before the last batch closed.
    assert any(s[-1] is not None and "pending" in s[:-1] for s in left)
    _assert_identical(reference["reference"], out)
    with h5py.File(out, "r") as f:
        assert bool(f.attrs["completed"]) and f.attrs["status"] == "completed"


@pytest.mark.slow  # verification tier (89 s of the default run)
@pytest.mark.parametrize("signum, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_signal_stops_at_a_chunk_with_one_line_then_resume_matches(
    reference, tmp_path, signum, code
):
    out = tmp_path / "stopped.h5"
    cache = reference["cache"]
    command = pdfrac_command("sweep", str(reference["scene"]), *VARY, "-o", str(out), cache=cache)
    proc = subprocess.Popen(command, stderr=subprocess.PIPE, text=True)
    wait_for(out)
    time.sleep(1.0)
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=120)
    if proc.returncode == 0:
        pytest.skip("the sweep finished before the signal arrived (a very fast machine)")
    lines = [line for line in err.splitlines() if line.strip()]
    name = signal.Signals(signum).name
    assert proc.returncode == code and "Traceback" not in err, err
    assert lines[-1].startswith(f"pdfrac: interrupted by {name} at step ")
    assert " in batch " in lines[-1]
    assert lines[-1].endswith(f"continue with: pdfrac sweep --resume {out}")
    data = pf.read_sweep(str(out))
    assert not data.completed and data.file_status.startswith(f"interrupted by {name}")
    resumed = pdfrac_command("sweep", "--resume", str(out), cache=cache)
    subprocess.run(resumed, check=True, capture_output=True)
    _assert_identical(reference["reference"], out)


def test_resume_refuses_other_members_and_a_completed_sweep(tmp_path, monkeypatch):
    scene = pf.Scene.from_toml(builtin_scene_text("small"))
    sweep = pf.Sweep.from_scene(scene, {"load.0.force.1": [0.5e9, 0.6e9]})
    out = str(tmp_path / "s.h5")
    real = pf.Sweep.batch

    def interrupt_in_second_batch(self, start, stop):
        if start == 1:  # a SIGINT as the second batch begins: it stops at its first chunk
            os.kill(os.getpid(), signal.SIGINT)
        return real(self, start, stop)

    with monkeypatch.context() as patch:
        patch.setattr(pf.Sweep, "batch", interrupt_in_second_batch)
        with pytest.raises(pf.RunInterrupted, match="in batch 2 of 2"):
            pf.solve_sweep(sweep, output=out, batch_size=1)
    other = pf.Sweep.from_scene(scene, {"load.0.force.1": [0.5e9, 0.7e9]})
    with pytest.raises(pf.RunFileError, match="other members"):
        pf.solve_sweep(other, output=out, resume=True)
    with pytest.raises(pf.RunFileError, match="batches of 1, not 2"):
        pf.solve_sweep(sweep, output=out, resume=True, batch_size=2)
    resumed = pf.solve_sweep(sweep, output=out, resume=True, keep_fields=True)
    whole = pf.solve_sweep(sweep, output=str(tmp_path / "w.h5"), batch_size=1, keep_fields=True)
    assert resumed.status == whole.status == ["completed"] * 2
    for key in whole.energies:
        np.testing.assert_array_equal(resumed.energies[key], whole.energies[key])
    for name in whole.fields:
        np.testing.assert_array_equal(resumed.fields[name], whole.fields[name])
    with pytest.raises(pf.RunFileError, match="the sweep is completed"):
        pf.solve_sweep(sweep, output=out, resume=True)
