"""The random draws of one NOISBPP step (seed Algorithm 1, steps 2 and 4:
uniform in the box, or centred for the guided clouds) and the array helpers
that keep XLA's CPU backend from fusing a cloud's inputs into every loop
that reads them (``materialise``, ``row_buffer``, ``stack_cols``,
``first_argmin``, ``reduce_rows``; issues 6 and 12 measured each).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp


def _uniform(bits, dtype):
    """U[0, 1) from 32-bit random words, one each, at float32 resolution
    (2^-23: the sample clouds need no finer grid than 1e-7 of their box)."""
    f = jax.lax.bitcast_convert_type((bits >> 9) | jnp.uint32(0x3F800000), jnp.float32) - 1.0
    return f.astype(dtype)


def _centred(bits, dtype):
    """Zero-mean, unit-variance draws from 32-bit words, one each: the sum
    of two U[0, 1) made from the word's halves (16 bits each), minus 1,
    times √6 (a triangular density on ±√6). The guided clouds are clipped
    to their boxes anyway; a normal's erfinv cost 17 ns a draw, a third of
    a NOISBPP step (issue 12)."""
    lo = (bits & jnp.uint32(0xFFFF)).astype(jnp.float32)
    hi = (bits >> 16).astype(jnp.float32)
    return ((lo + hi + 1.0) * (1.0 / 65536.0) - 1.0).astype(dtype) * jnp.sqrt(6.0).astype(dtype)


def step_draws(key, n_s: int, n_guided: int, N: int, dtype):
    """One NOISBPP step's random numbers, (2, N, N_S), joint-major as the
    clouds are built (``stack_cols``): [0] for the configuration cloud, [1]
    for the velocities; in each, columns ``:n_guided`` are ``_centred``
    (the guided clouds) and the rest ``_uniform``. One 32-bit word each,
    sample j's word for joint i being word (j, i) of the step's
    ``(2, N_S, N)`` draw.

    Written into a buffer, one in-place update per cloud (``row_buffer``):
    left to itself, XLA's CPU backend fuses threefry into the loops that
    build the clouds, 20× slower than the same words drawn on their own
    (issue 12). A product with the identity (``materialise``) did the same
    at the price of a batched dot and a copy, and the clouds then
    transposed the draws (issue 24)."""
    bits = jnp.swapaxes(jax.random.bits(key, (2, n_s, N), jnp.uint32), 1, 2)
    cols = jnp.arange(n_s)[None, None, :]
    x = jnp.where(cols < n_guided, _centred(bits, dtype), _uniform(bits, dtype))
    return row_buffer([x[0], x[1]])


def stack_cols(a, b):
    """``concatenate([a, b], axis=1)`` of two (N, ·) clouds as two in-place
    updates of one (N, S) buffer, which XLA materialises: a concatenate
    would be fused into the cost of the cloud and its random draws
    re-evaluated at every use (1.8x slower velocity cost, issue 6).

    The clouds are built joint-major, each joint's N_S samples contiguous,
    which is the layout their costs read (one (N_S,) row per joint). Built
    sample-major and transposed, XLA's CPU backend kept the (N_S, N) buffer
    and the cost of the configuration cloud read it at a stride of N
    (issue 24)."""
    out = jnp.zeros(a.shape[:1] + (a.shape[1] + b.shape[1],), a.dtype)
    return out.at[:, : a.shape[1]].set(a).at[:, a.shape[1] :].set(b)


def row_buffer(rows):
    """``jnp.stack(rows)`` (arrays of one shape) as in-place updates of one
    buffer, which XLA materialises: each row is computed once, by the
    fusion that writes it, before the loops that read the buffer. A stack
    would be fused into each of them and its rows re-evaluated at every
    use; ``materialise``'s product with the identity does what this does
    at the price of a batched dot and a concatenation, a fifth of a
    velocity step for its midpoints' cloud (issue 24; the same values)."""
    out = jnp.zeros((len(rows),) + rows[0].shape, rows[0].dtype)
    for k, r in enumerate(rows):
        out = out.at[k].set(r)
    return out


def col(v):
    return v[:, None]  # (N,) → (N, 1), against (N, S)


def materialise(*xs):
    """``xs`` (vectors of one shape), computed once into a buffer before the
    sample clouds use them.

    XLA's CPU backend fuses a per-step vector into every loop over the
    samples that reads it and recomputes it for each sample: the ~200
    selects, square roots and divisions behind a rate interval, 256 times
    (a third of a NOISBPP step, issue 12). ``optimization_barrier`` does not
    stop it (the CPU pipeline drops barriers before fusion); a product with
    the identity does, as a dot's operands are materialised. Exact for
    finite values (the callers' are)."""
    x = jnp.stack(xs)
    x = jnp.matmul(jnp.eye(len(xs), dtype=x.dtype), x, precision=jax.lax.Precision.HIGHEST)
    return tuple(x[i] for i in range(len(xs)))


def solid(flag):
    """A scalar bool ``flag`` computed once into a buffer (``materialise``).

    A condition behind costly work (an IK, its clearances and rates) read
    by several selects, one per leaf of a ``jnp.where(good, new, old)``
    over a pytree, is otherwise fused into each of them, and XLA's CPU
    backend re-evaluates all of that work once per leaf: six copies of the
    capture state's FK and clearances in ``refine_capture`` (with
    the clearances of one configuration read from a buffer, its optimised HLO 6.9 -> 2.3 MB,
    issue 24). Exact."""
    f = jnp.asarray(flag, jnp.result_type(float))[None]
    return materialise(f, jnp.zeros_like(f))[0][0] != 0  # two rows: a 1×1 product is simplified away


def first_argmin(c):
    """``argmin`` of a cloud's costs (S,), the first index on ties.

    The least cost by a plain min, then the least index that attains it
    by an integer min: two vectorised reductions. ``jnp.argmin``'s
    variadic reduction is not vectorised by XLA's CPU backend, which also
    fused the whole cost computation into it: the two argmins of a NOISBPP
    step took 17 ms per 100 scenarios, 40% of the step (issue 12)."""
    m = jnp.min(c)
    idx = jnp.arange(c.shape[0], dtype=jnp.int32)
    return jnp.min(jnp.where(c == m, idx, c.shape[0] - 1))


def reduce_rows(op, x):
    """Reduce (N, S) over its N rows by the elementwise ``op``, unrolled.

    XLA's CPU reduction over a leading axis of 7 (the middle axis under the
    scenario vmap) is neither vectorised nor fused with its producer well:
    ``jnp.all(lo <= hi, axis=0)`` of the rate intervals took 7.9 ms per
    step of 100 scenarios against 2.3 ms unrolled (issue 12)."""
    out = x[0]
    for j in range(1, x.shape[0]):
        out = op(out, x[j])
    return out
