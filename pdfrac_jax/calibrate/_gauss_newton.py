"""The Gauss-Newton side of an inverse fit: Levenberg-Marquardt steps on the weighted
residuals and the covariance of the fitted log-factors at an optimum."""

import jax.numpy as jnp
import numpy as np


def gauss_newton(residuals, jacobian, names):
    """The Gauss-Newton approximation at an optimum, from the weighted residuals r [N] and
    their Jacobian J [N, p] with respect to the log-factors.

    Returns:
        A dict: sigma2 = |r|^2 / (N - p) (the misfit's variance in the loss's units),
        covariance of the log-factors sigma2 (J^T J)^-1 [p, p], std of the factors
        (exp(theta) times that of theta: relative errors), correlation [p, p], the
        eigenvalues of J^T J (ascending) and their eigenvectors (columns: the weakest
        direction first, the valley along which a fit is least determined) and their
        condition number.
    """
    r, J = np.asarray(residuals, np.float64), np.asarray(jacobian, np.float64)
    n, p = J.shape
    normal = J.T @ J
    sigma2 = float(r @ r) / max(n - p, 1)
    inverse = np.linalg.pinv(normal)
    covariance = sigma2 * inverse
    std = np.sqrt(np.clip(np.diag(covariance), 0.0, None))
    # from (J^T J)^-1 itself: defined at a zero misfit too (a noise-free record's truth)
    scale = np.sqrt(np.clip(np.diag(inverse), 0.0, None))
    correlation = inverse / np.maximum(np.outer(scale, scale), np.finfo(float).tiny)
    eigenvalues, eigenvectors = np.linalg.eigh(normal)
    return dict(
        names=list(names),
        sigma2=sigma2,
        covariance=covariance,
        std=std,
        correlation=correlation,
        eigenvalues=eigenvalues,
        eigenvectors=eigenvectors,
        condition=float(eigenvalues[-1] / eigenvalues[0]) if eigenvalues[0] > 0 else np.inf,
    )


def levenberg_marquardt(vector, jacobian_at, residuals_at, steps, out=None, longest=64):
    """`steps` Levenberg-Marquardt steps from the log-factors `vector` [p];
    `jacobian_at(v)` gives (residuals [N], J [N, p]), `residuals_at(v)` the residuals
    alone (a forward run: trials cost no Jacobian). A step that does not lower the loss
    is refused and the damping raised tenfold; one that does is doubled while the loss
    keeps falling, up to `longest` times: on the seed's plate the linearised misfit of
    the oscillating probe signals was 3x the true one (cosine 0.46), so plain
    Gauss-Newton steps crept along the C-load valley at a fifth of the way a step.

    Returns:
        (vector, residuals, J) at the last accepted point, and the losses: the start's,
        then each accepted step's.
    """

    def loss_of(r):
        return float(jnp.sum(r**2))

    residuals, jac = jacobian_at(vector)
    damping, accepted = 1e-3, [loss_of(residuals)]
    for _ in range(steps):
        normal = jac.T @ jac
        step = jnp.linalg.solve(normal + damping * jnp.diag(jnp.diag(normal)), jac.T @ residuals)
        trial = vector - step
        trial_loss = loss_of(residuals_at(trial))
        if trial_loss < accepted[-1]:
            scale = 1
            while scale < longest:
                longer = vector - 2 * scale * step
                longer_loss = loss_of(residuals_at(longer))
                if not longer_loss < trial_loss:
                    break
                trial, trial_loss, scale = longer, longer_loss, 2 * scale
            vector, damping = trial, damping / 10
            residuals, jac = jacobian_at(vector)
            accepted.append(loss_of(residuals))
        else:
            damping *= 10
        if out is not None:
            shown = ", ".join(f"{float(v):.5f}" for v in jnp.exp(vector))
            out(f"  Gauss-Newton step: loss {accepted[-1]:.3e}; factors {shown}")
    return vector, residuals, jac, accepted
