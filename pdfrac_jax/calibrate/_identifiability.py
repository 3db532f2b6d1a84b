"""What a record can identify: the loss over a grid of factors (the valleys a fit
follows) and, per observable, how strongly and how separately it sees each parameter
(its own Gauss-Newton correlations at a point)."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._gauss_newton import gauss_newton
from ._inverse import _jacobian, misfit_for


@eqx.filter_jit
def _losses(vectors, names, setup, misfit):
    def loss(v):
        return misfit.loss(dict(zip(names, v, strict=True)), setup)

    return jax.vmap(loss)(vectors)


def loss_landscape(setup, record: str, factors: dict, *, batch: int = 64) -> np.ndarray:
    """The fit's loss at factor points: `factors` {name: [n] factors} (all of one
    length: n points; names as in `run_inverse`), evaluated as batched forward runs of
    `batch` points. Returns [n] losses."""
    names = tuple(sorted(factors))
    vectors = np.log(np.stack([np.asarray(factors[k], np.float64) for k in names], axis=-1))
    misfit = misfit_for(setup, record)
    dtype = jnp.result_type(float)
    out = [
        np.asarray(_losses(jnp.asarray(vectors[i : i + batch], dtype), names, setup, misfit))
        for i in range(0, len(vectors), batch)
    ]
    return np.concatenate(out)


def observable_sensitivity(setup, record: str, factors: dict) -> dict:
    """Per observable of the record (and "all"), at `factors` {name: factor}: the
    Gauss-Newton analysis of its rows of the weighted residuals' Jacobian alone.

    Returns:
        {observable: dict(sensitivity={name: |d r / d log-factor|} (in the loss's
        square-root units: how much that series alone moves for a relative change of
        the parameter), and the `gauss_newton` dict of those rows (correlation,
        condition, weakest direction))}.
    """
    names = tuple(sorted(factors))
    misfit = misfit_for(setup, record)
    dtype = jnp.result_type(float)
    vector = jnp.log(jnp.asarray([factors[k] for k in names], dtype))
    residuals, jac = (np.asarray(a, np.float64) for a in _jacobian(vector, names, setup, misfit))
    out, first = {}, 0
    rows = {k: int(v.size) for k, v in misfit.target.items()} | {"all": None}
    for name, size in rows.items():
        part = slice(None) if size is None else slice(first, first + size)
        first += size or 0
        J, r = jac[part], residuals[part]
        out[name] = dict(
            sensitivity={k: float(np.linalg.norm(J[:, i])) for i, k in enumerate(names)},
            gauss_newton=gauss_newton(r, J, names),
        )
    return out
