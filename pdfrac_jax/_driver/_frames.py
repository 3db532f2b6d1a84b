"""One saved frame: the requested fields and energies of a state, computed under jit."""

from .._conditions import reactions
from .._energies import energies
from .._fields import FIELDS
from .._jit import dispatch_jit
from .._model import failure_and_process_zone
from .._state import State
from .._stepper import Simulation


def _frame(sim: Simulation, state: State, fields: tuple[str, ...], with_energies: bool):
    out = {name: FIELDS[name].compute(sim, state) for name in FIELDS if name in fields}
    if with_energies:
        e = energies(sim, state)
        e["failure"], e["process_zone"] = failure_and_process_zone(
            sim.model, sim.lattice, state.intact, state.history
        )
        out["energies"] = e
        if sim.motions or sim.impactors:  # the reactions are saved with the energies
            out["reactions"] = reactions(sim, state)
    return out


_frame_program = dispatch_jit(_frame, light=True)


def compute_frame(
    sim: Simulation, state: State, fields: tuple[str, ...], *, energies: bool = True
) -> dict:
    """The fields and energies of one state; only what is asked for is computed.

    Arguments:
        sim: the Simulation.
        state: the State to read.
        fields: names from `pdfrac_jax.FIELDS` ("u", "v", "damage", "W", "Z").
        energies: also the energies (kinetic, elastic, damage, external_work, residual,
            failure, process_zone; J/m in 2D) under the key "energies", and with
            prescribed motion the conditions' reactions under "reactions" ({"force":
            [n_motions, d] N/m in 2D, "displacement": [n_motions, d] m}).

    Returns:
        {name: array} in the solver's layout ([d, *grid] for vectors, [*grid] otherwise),
        on the device and possibly not yet computed (JAX's asynchronous dispatch):
        `jax.device_get` fetches it.
    """
    unknown = [f for f in fields if f not in FIELDS]
    if unknown:
        raise ValueError(f"compute_frame: unknown field(s) {unknown}; choose from {tuple(FIELDS)}.")
    return _frame_program(sim, state, tuple(fields), energies)
