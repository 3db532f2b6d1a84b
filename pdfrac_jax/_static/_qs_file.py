"""A quasi-static run file: the dynamic run file's layout with load times for frames.

/time holds the load times (s); /fields, /energies and /reactions one row per load time
(the reactions are the equilibrium's: what each grip exerts on the body, N/m in 2D,
against the mean displacement of its nodes, m: the load-displacement curve);
/quasi_static the solver's record per load time; the root attribute scheme =
"quasi_static". A restart point follows every load time (State.step counts them), so
an interrupted run resumes after its last whole load time.
"""

import numpy as np

from .._driver._loop import host_state
from .._driver._solve import create_run_file, state_from_host
from .._errors import RunFileError, RunInterrupted
from .._runfile import H5Writer

# The solver's record per load time: name -> dtype (units "1": counts and flags).
COLUMNS = {
    "newton_steps": np.int64,
    "rounds": np.int64,
    "broken": np.int64,
    "unstable": np.bool_,
    "converged": np.bool_,
    "relaxation_iterations": np.int64,
}
DESCRIPTION = (
    "per load time: Newton steps (all rounds), rounds (equilibria solved: 1 + those "
    "that broke bonds), bonds broken, unstable (the crack grew between two load times "
    "as a dynamic event), the last Newton's convergence, dynamic relaxation iterations"
)


class QuasiStaticFile:
    """Writes each load time's equilibrium to a run file as it is solved."""

    def __init__(self, writer: H5Writer, fields: tuple[str, ...], n_times: int):
        self.writer = writer
        self.fields = fields
        self.n_times = n_times

    @classmethod
    def create(cls, path: str, setup, n_times: int, *, overwrite: bool = False):
        fields = setup.saveat.all_fields
        writer = create_run_file(
            setup,
            path,
            state=setup.state,
            fields=fields,
            energies=True,
            planned=dict.fromkeys(fields, n_times),
            overwrite=overwrite,
            extra=dict(
                attrs={"scheme": "quasi_static", "load_times": n_times},
                series={f"quasi_static/{k}": (dtype, "1") for k, dtype in COLUMNS.items()},
            ),
        )
        writer.file["quasi_static"].attrs["description"] = DESCRIPTION
        return cls(writer, fields, n_times)

    @classmethod
    def reopen(cls, path: str, setup, times: np.ndarray):
        """(the file, the state after its last whole load time, that time's index + 1,
        the largest reaction there or None)."""
        writer, saved = H5Writer.reopen(path, lattice=setup.simulation.lattice)
        try:
            f = writer.file
            if f.attrs.get("scheme") != "quasi_static":
                raise RunFileError(
                    f"--resume {path!r} is a dynamic run file; resume it with pdfrac_jax.solve."
                )
            state = state_from_host(saved, setup.state, path)
            done = int(state.step)
            written = f["time"][:done]
            if int(f.attrs["load_times"]) != len(times) or not np.allclose(
                written, times[:done], rtol=1e-12, atol=0.0
            ):
                raise RunFileError(
                    f"--resume {path!r}: its load times differ from this run's; resume "
                    "with the scene (the load times) it was run with."
                )
            last = None
            if done and "reactions" in f:
                last = float(np.max(np.abs(f["reactions/force"][done - 1]), initial=0.0))
        except BaseException:
            writer.close(completed=False, status="stopped: resume refused")
            raise
        return cls(writer, setup.saveat.all_fields, len(times)), state, done, last

    def write(self, t: float, frame: dict, reactions, row: dict, state) -> None:
        """One load time: its frame (`compute_frame` of `state` with this file's fields,
        on the host; the equilibrium's reactions put in place of the dynamic ones), its
        record, then a restart point at `state`."""
        frame = dict(frame, quasi_static=row)
        if "reactions" in frame:
            force = np.asarray(reactions, frame["reactions"]["force"].dtype)
            frame["reactions"] = dict(frame["reactions"], force=force)
        self.writer.write_frame(t, frame)
        self.writer.write_restart(host_state(state))


def interruption(stop, done: int, n_times: int, t: float, path: str | None) -> RunInterrupted:
    """The RunInterrupted of a quasi-static run stopped by `stop`'s signal after its
    load time `done` (1-based) of n_times, at time t (s)."""
    where = f"; restart point in {path}" if path is not None else ""
    return RunInterrupted(
        f"interrupted by {stop.signal_name} after load time {done} of {n_times} "
        f"(t = {t:.6g} s{where})",
        step=done,
        time=t,
        signal_name=stop.signal_name,
    )
