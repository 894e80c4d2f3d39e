"""Preconditioned conjugate gradients with iteration count and residual, differentiated by the adjoint solve."""
from __future__ import annotations

from typing import TYPE_CHECKING

import jax
import jax.numpy as jnp

if TYPE_CHECKING:
    pass
from jaxmps.numerics.ppe.system import PPESystem


def pcg(matvec, b, x0, precond, tol, maxiter):
    """Preconditioned conjugate gradients.

    Args:
      matvec: x -> A x (A symmetric positive definite).
      b, x0: (N,) right-hand side and initial guess.
      precond: r -> M^-1 r, a symmetric positive-definite preconditioner.
      tol: stop when |b - A x| <= tol |b|. maxiter: iteration limit.

    Returns:
      (x, iterations, relative_residual): the residual is recomputed from x (the recurrence
      drifts slightly from it in floating point).
    """
    bnorm = jnp.sqrt(jnp.vdot(b, b))
    tiny = jnp.finfo(b.dtype).tiny
    r0 = b - matvec(x0)
    z0 = precond(r0)
    rz0 = jnp.vdot(r0, z0)
    thresh2 = (tol * bnorm) ** 2

    def cond(carry):
        return (carry[4] > thresh2) & (carry[5] < maxiter)

    def body(carry):  # |r|^2 for the stopping test is computed beside r.z (no extra pass)
        x, r, p, rz, _, k = carry
        ap = matvec(p)
        alpha = rz / jnp.maximum(jnp.vdot(p, ap), tiny)
        x = x + alpha * p
        r = r - alpha * ap
        z = precond(r)
        rz_new, rr = jnp.vdot(r, z), jnp.vdot(r, r)
        p = z + (rz_new / jnp.maximum(rz, tiny)) * p
        return x, r, p, rz_new, rr, k + 1

    carry = (x0, r0, z0, rz0, jnp.vdot(r0, r0), jnp.int32(0))
    x, r, _, _, _, k = jax.lax.while_loop(cond, body, carry)
    res_vec = b - matvec(x)
    # the 2-norm scaled by the max-norm (overflow-safe, as BLAS nrm2). Two reductions of the
    # one product also make XLA's CPU backend keep A x one loop fusion: fused into a single
    # reduction it splits it into K gathers and a library reduce (~1 ms a step at dx 0.01,
    # as much as three CG iterations)
    scale = jnp.maximum(jnp.max(jnp.abs(res_vec)), tiny)
    res = scale * jnp.sqrt(jnp.sum((res_vec / scale) ** 2)) / jnp.maximum(bnorm, tiny)
    return x, k, jnp.where(bnorm > 0, res, 0.0)


def jacobi(system: PPESystem):
    """M^-1 r = r / A_ii."""
    inv_diag = 1.0 / system.diag
    return lambda r: inv_diag * r


def solve(system: PPESystem, x0: jax.Array, tol: float, maxiter: int, precond=None):
    """Solve A p = b; differentiable by the adjoint solve (A is symmetric).

    Args:
      system: the PPE of this step.
      x0: (R,) warm start (the previous pressure of the system's rows), Pa; carries no
        gradient.
      tol: relative residual at which to stop. Gradients are as accurate as this tolerance.
      maxiter: iteration limit.
      precond: r -> M^-1 r (default Jacobi). It only steers the iteration: no gradient flows
        through it.

    Returns:
      (p (R,), iterations, relative_residual).
    """
    x0 = jax.lax.stop_gradient(jnp.where(system.inner, x0, 0.0))
    if precond is None:
        precond = jacobi(jax.lax.stop_gradient(system))

    def _solve(matvec, b):
        x, k, res = pcg(matvec, b, x0, precond, tol, maxiter)
        return x, (k, res)

    def _solve_adjoint(matvec, b):  # cold start: the adjoint rhs is unrelated to x0
        # The cotangents of a chaotic rollout grow exponentially backwards in time; CG's inner
        # products square them and overflow at |b| ~ 1e154 (float64) long before the gradient
        # itself would. Solve for b / s with s the power of two nearest max |b| (exact scaling,
        # the same iterates) and scale back.
        big = jnp.max(jnp.abs(b))
        s = jnp.where(big > 0, jnp.exp2(jnp.round(jnp.log2(jnp.where(big > 0, big, 1.0)))), 1.0)
        x, k, res = pcg(matvec, b / s, jnp.zeros_like(b), precond, tol, maxiter)
        return x * s, (k, res)

    p, (k, res) = jax.lax.custom_linear_solve(
        system.matvec, system.rhs, _solve, _solve_adjoint, symmetric=True, has_aux=True)
    return p, k, res
