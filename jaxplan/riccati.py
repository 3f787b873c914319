"""Continuous-time algebraic Riccati equation, in pure JAX.

``AᵀP + PA − P B R⁻¹ Bᵀ P + Q = 0``, stabilising solution.

Algorithm (chosen for fixed shapes under ``jit``/``vmap``, no callbacks):

1. Matrix sign function of the Hamiltonian ``H = [[A, −BR⁻¹Bᵀ], [−Q, −Aᵀ]]``
   by Newton's iteration with determinant scaling (Byers 1987), a fixed number
   of iterations. The stable invariant subspace ``[I; P]`` is the kernel of
   ``sign(H) + I``, which gives ``P`` by a (normal-equation) least squares.
2. A fixed number of Newton–Kleinman refinement steps on the residual,
   each one Lyapunov solve, which brings ``P`` to float64 accuracy.

The derivative is defined by the implicit-function theorem (a single
Lyapunov solve with the closed-loop matrix), not by differentiating through
the iterations; forward and reverse mode both work.

Requires (A, B) stabilisable and (Q, A) detectable, so that ``H`` has no
eigenvalue on the imaginary axis. For an unsolvable problem the result is
not finite; callers treat that as data (``NONFINITE``), never as an error.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

__all__ = [
    "solve_care",
    "refine_care",
    "newton_kleinman_step",
    "lqr_gain",
    "solve_lyapunov",
    "solve_lyapunov_sym",
    "lyapunov_sym_factor",
    "lyapunov_sym_solve",
    "care_residual",
]

SIGN_ITERS = 40
REFINE_ITERS = 2


def solve_lyapunov(F, C):
    """Solve ``Fᵀ X + X F = C`` for X (n×n) by its Kronecker form.

    Sized for the small systems of this package (n ≤ ~10: an n²×n² solve).
    """
    n = F.shape[-1]
    eye = jnp.eye(n, dtype=F.dtype)
    # Row-major vec: vec(M X N) = (M ⊗ Nᵀ) vec(X).
    L = jnp.kron(F.T, eye) + jnp.kron(eye, F.T)
    return jnp.linalg.solve(L, C.reshape(-1)).reshape(n, n)


def _sym_operator(n: int):
    """Constant tensor T (n², m, m), m = n(n+1)/2, with the symmetric
    Lyapunov operator ``X ↦ FᵀX + XF`` on the upper entries of X equal to
    ``vec(F) @ T`` (row-major vec).

    Equation (i, j), i ≤ j, reads ``Σ_k F_ki X_kj + Σ_k X_ik F_kj``; the
    unknown x_ab (a ≤ b) stands for X_ab and X_ba, so its coefficient is
    ``[j=b] F_ai + [j=a, a≠b] F_bi + [i=a] F_bj + [i=b, a≠b] F_aj``.
    """
    iu, ju = np.triu_indices(n)
    m = len(iu)
    T = np.zeros((n * n, m, m))
    for r, (i, j) in enumerate(zip(iu, ju, strict=True)):
        for c, (a, b) in enumerate(zip(iu, ju, strict=True)):
            if j == b:
                T[a * n + i, r, c] += 1
            if j == a and a != b:
                T[b * n + i, r, c] += 1
            if i == a:
                T[b * n + j, r, c] += 1
            if i == b and a != b:
                T[a * n + j, r, c] += 1
    return iu, ju, T


_SYM_OPS: dict = {}


def solve_lyapunov_sym(F, C):
    """``solve_lyapunov`` for a symmetric right-hand side C: the solution is
    symmetric, so only its n(n+1)/2 upper entries are unknowns (21 for n = 6
    instead of 36: a 5× smaller dense solve). The 21×21 operator is one
    product ``vec(F) @ T`` with a constant T (under vmap a single matrix
    product for the whole batch, not a Kronecker product and a gather per
    scenario)."""
    return lyapunov_sym_solve(lyapunov_sym_factor(F), C)


def lyapunov_sym_factor(F):
    """LU factors of the symmetric Lyapunov operator of F, for several
    ``lyapunov_sym_solve`` with the same F (``solve_lyapunov_sym`` in two
    halves)."""
    n = F.shape[-1]
    if n not in _SYM_OPS:
        _SYM_OPS[n] = _sym_operator(n)
    _, _, T = _SYM_OPS[n]
    m = T.shape[-1]
    Ls = (F.reshape(-1) @ jnp.asarray(T.reshape(n * n, m * m), F.dtype)).reshape(m, m)
    return jax.scipy.linalg.lu_factor(Ls)


def lyapunov_sym_solve(factors, C):
    """Solve ``Fᵀ X + X F = C`` (C symmetric) from ``lyapunov_sym_factor(F)``."""
    n = C.shape[-1]
    iu, ju, _ = _SYM_OPS[n]
    x = jax.scipy.linalg.lu_solve(factors, C[iu, ju])
    X = jnp.zeros((n, n), C.dtype).at[iu, ju].set(x)
    return X + jnp.triu(X, 1).T


def care_residual(A, B, Q, R, P):
    """``AᵀP + PA − P B R⁻¹ Bᵀ P + Q`` (zero at the solution)."""
    return _residual(A, B @ jnp.linalg.solve(R, B.T), Q, P)


def _residual(A, G, Q, P):
    """``care_residual`` with ``G = B R⁻¹ Bᵀ`` already formed."""
    return A.T @ P + P @ A - P @ G @ P + Q


def _sym(X):
    return 0.5 * (X + X.T)


def _matrix_sign(H):
    m = H.shape[-1]

    def body(_, Z):
        # Determinant scaling |det Z|^(-1/m) speeds up the first iterations;
        # once converged det = ±1 and the scaling is the identity.
        _, logdet = jnp.linalg.slogdet(Z)
        c = jnp.exp(-logdet / m)
        Zi = jnp.linalg.inv(Z)
        return 0.5 * (c * Z + Zi / c)

    return jax.lax.fori_loop(0, SIGN_ITERS, body, H)


def _solve_care_impl(A, B, Q, R):
    n = A.shape[-1]
    eye = jnp.eye(n, dtype=A.dtype)
    G = B @ jnp.linalg.solve(R, B.T)
    H = jnp.block([[A, -G], [-Q, -A.T]])
    W = _matrix_sign(H)
    W11, W12 = W[:n, :n], W[:n, n:]
    W21, W22 = W[n:, :n], W[n:, n:]
    # (W + I)[I; P] = 0  ->  [W12; W22 + I] P = -[W11 + I; W21]
    M = jnp.concatenate([W12, W22 + eye], axis=0)
    rhs = -jnp.concatenate([W11 + eye, W21], axis=0)
    P = _sym(jnp.linalg.solve(M.T @ M, M.T @ rhs))
    return refine_care(A, B, Q, R, P, REFINE_ITERS)


def refine_care(A, B, Q, R, P0, iters: int):
    """Newton–Kleinman iterations on the CARE residual, from P0.

    Each step solves ``Fᵀ ΔP + ΔP F = −Res(P)`` with ``F = A − B R⁻¹ Bᵀ P``
    for the n(n+1)/2 entries of the symmetric ΔP (``solve_lyapunov_sym``:
    1.5× faster guidance than the n²-unknown Kronecker solve, issue 6).
    Quadratic convergence when ``A − B R⁻¹ Bᵀ P0`` is Hurwitz; used as a warm
    start when the weights change a little (the adaptive guidance), where
    4 steps reach ~1e-10 relative accuracy for a 50% change in d.
    ``iters`` is static. Not differentiable by the implicit rule: use
    ``solve_care`` for gradients.
    """
    G = B @ jnp.linalg.solve(R, B.T)

    return jax.lax.fori_loop(0, iters, lambda _, P: newton_kleinman_step(A, G, Q, P)[0], P0)


def newton_kleinman_step(A, G, Q, P):
    """One Newton–Kleinman step of ``refine_care`` with ``G = B R⁻¹ Bᵀ``
    formed: ``(P + ΔP, factors)``, where ``factors`` are the LU factors of
    the Lyapunov operator of ``F = A − G P`` it solved (``lyapunov_sym_factor``),
    for further solves with the same operator."""
    fac = lyapunov_sym_factor(A - G @ P)
    return _sym(P + lyapunov_sym_solve(fac, -_sym(_residual(A, G, Q, P)))), fac


@jax.custom_jvp
def solve_care(A, B, Q, R):
    """Stabilising solution P of the continuous-time algebraic Riccati equation.

    Args:
      A: (n, n) state matrix.
      B: (n, m) input matrix.
      Q: (n, n) state weight, symmetric positive semi-definite.
      R: (m, m) control weight, symmetric positive definite.

    Returns:
      P: (n, n), symmetric positive semi-definite, with ``A − B R⁻¹ Bᵀ P``
      Hurwitz. jit-, vmap- and grad-able (implicit-function-theorem JVP).
    """
    return _solve_care_impl(A, B, Q, R)


@solve_care.defjvp
def _solve_care_jvp(primals, tangents):
    A, B, Q, R = primals
    dA, dB, dQ, dR = tangents
    P = solve_care(A, B, Q, R)
    Rinv = jnp.linalg.inv(R)
    F = A - B @ Rinv @ B.T @ P
    dRinv = -Rinv @ dR @ Rinv
    dG = dB @ Rinv @ B.T + B @ dRinv @ B.T + B @ Rinv @ dB.T
    # Differentiate the residual at fixed P, then solve Fᵀ dP + dP F = -M.
    Mt = dA.T @ P + P @ dA - P @ dG @ P + dQ
    dP = _sym(solve_lyapunov(F, -Mt))
    return P, dP


def lqr_gain(A, B, Q, R):
    """Infinite-horizon LQR gain ``K = R⁻¹ Bᵀ P`` (shape (m, n)); ``u = −K x``."""
    P = solve_care(A, B, Q, R)
    return jnp.linalg.solve(R, B.T @ P)
