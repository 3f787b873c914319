"""Small helpers shared by the batched entry points."""

from __future__ import annotations

import math
from fractions import Fraction

import jax
import jax.numpy as jnp


def _strong(x):
    x = jnp.asarray(x)
    return jnp.asarray(x, dtype=x.dtype)


def strong_dtypes(tree):
    """Give every leaf an explicit (non-weak) dtype.

    A leaf made from a Python scalar (``jnp.full(n, 0.01)``) is weakly typed
    and would be a new signature for ``jit``, hence a recompile.
    """
    return jax.tree_util.tree_map(_strong, tree)


def cast_floats(tree, dtype):
    """Every floating-point leaf of ``tree`` in ``dtype``; other leaves (ints,
    bools, keys) as they are. ``planner.cloud_precision: float32`` (issue 24)."""

    def cast(x):
        return x.astype(dtype) if jnp.issubdtype(x.dtype, jnp.floating) else x

    return jax.tree_util.tree_map(cast, tree)


def batched_as(tree, ref):
    """``tree`` unchanged, but varying over a ``vmap``'d axis wherever
    ``ref`` does: each leaf goes through a select of itself by a predicate
    computed from ``ref`` (``ref == ref``), which XLA folds away.

    For the initial carry of a loop under ``vmap``: a carry that starts
    unbatched (a campaign constant such as ``q0``) and becomes batched in
    the body makes JAX batch the loop's body a second time (the batching
    rule's fixpoint), and every loop nested in it again; the approach's
    scans were traced three times over (issue 24, cold start). The values
    are the same (the outcome digests of tests/digests.py did not move)."""
    r = jnp.ravel(jnp.asarray(ref))[0]
    same = r == r
    return jax.tree_util.tree_map(lambda x: jnp.where(same, x, x), tree)


# π/2 to 120 decimals, for the Cody–Waite split of ``sincos``.
_PI_2 = (
    "1.57079632679489661923132169163975144209858469968755291048747"
    "2296153908203143104499314017412671058533991074043256641153323"
)


def _split_pi_2(mant: int):
    """π/2 as three floats whose sum is exact to ~3·mant bits, the first two
    with ``mant // 2 + 6`` significant bits, so that ``k·part`` is exact in
    floating point for |k| < 2^(mant − (mant // 2 + 6))."""
    bits = mant // 2 + 6
    rest = Fraction(_PI_2)
    parts = []
    for _ in range(2):
        scale = Fraction(2) ** (bits - math.frexp(float(rest))[1])  # rest < 2^frexp exponent
        hi = Fraction(int(rest * scale)) / scale  # truncated to `bits` bits
        parts.append(float(hi))
        rest -= hi
    parts.append(float(rest))
    return parts


_SPLITS = {jnp.dtype(jnp.float64): _split_pi_2(53), jnp.dtype(jnp.float32): _split_pi_2(24)}
# Taylor coefficients, highest first: sin r = r + r³·P(r²), cos r = 1 − r²/2 + r⁴·Q(r²).
_SIN_C = [(-1) ** n / math.factorial(2 * n + 1) for n in range(8, 0, -1)]
_COS_C = [(-1) ** n / math.factorial(2 * n) for n in range(9, 1, -1)]


@jax.jit  # traced once under the scenario vmap (see kinematics.py, issue 24)
def sincos(x):
    """``(sin x, cos x)`` as plain arithmetic: Cody–Waite reduction by π/2
    (three-part constant) and Taylor polynomials on [−π/4, π/4] (to r¹⁷ and
    r¹⁸, truncation below 1e-19), then the quadrant by selects.

    Within 2 ulp of ``numpy.sin``/``cos`` for |x| < 2^20 in float64 (and
    |x| < 64 in float32; tests/test_kinematics.py). It exists for speed:
    XLA's CPU backend evaluates ``sin`` and ``cos`` element by element
    (about 6 ns each in float64) and re-evaluates them in every fusion that
    reads them, whereas this vectorises with the arithmetic around it
    (issue 6: the DH frames of the NOISBPP sample clouds)."""
    x = jnp.asarray(x)
    hi, mid, lo = _SPLITS[jnp.dtype(x.dtype)]
    k = jnp.round(x * (2.0 / math.pi))
    r = ((x - k * hi) - k * mid) - k * lo
    r2 = r * r
    ps = _SIN_C[0]
    for c in _SIN_C[1:]:
        ps = ps * r2 + c
    pc = _COS_C[0]
    for c in _COS_C[1:]:
        pc = pc * r2 + c
    s = r + r * r2 * ps
    c = (1.0 - 0.5 * r2) + (r2 * r2) * pc
    n = k - 4.0 * jnp.floor(0.25 * k)  # quadrant, 0..3
    sin = jnp.where(n == 0, s, jnp.where(n == 1, c, jnp.where(n == 2, -s, -c)))
    cos = jnp.where(n == 0, c, jnp.where(n == 1, -s, jnp.where(n == 2, -c, s)))
    return sin, cos


def unroll_threefry_on_cpu() -> bool:
    """Lower JAX's threefry PRNG on the CPU as one unrolled function, the
    lowering JAX uses on other platforms, instead of its rolled loop of 5
    round groups (each a pass over memory). The same bits, in a single
    fused pass: the NOISBPP draws 1.5x faster, the planner 8% (issue 6).

    Uses JAX internals (``jax._src.prng``); where they are missing the
    default lowering stays and False is returned. Called on importing
    jaxplan; it changes no value (tests/test_kinematics.py compares the
    draws with a process that never imports jaxplan)."""
    try:
        from jax._src import prng
        from jax._src.interpreters import mlir

        mlir.register_lowering(prng.threefry2x32_p, prng._threefry2x32_lowering_rule, platform="cpu")
    except (ImportError, AttributeError):
        return False
    return True


VECTOR_WIDTH_FLAG = "--xla_cpu_prefer_vector_width=512"


def _has_avx512(cpuinfo: str = "/proc/cpuinfo") -> bool:
    """Whether the first CPU's ``flags`` line of ``cpuinfo`` lists avx512f."""
    try:
        with open(cpuinfo) as f:
            for line in f:
                if line.startswith("flags"):
                    return "avx512f" in line.split(":", 1)[-1].split()
    except OSError:
        pass
    return False


def _width_is_set(flags: str) -> bool:
    """Whether ``XLA_FLAGS`` = ``flags`` leaves the vector width to the user:
    it sets one, or names a flags file (XLA reads a value that does not
    start with '-' as a file's path, which jaxplan does not open)."""
    return "xla_cpu_prefer_vector_width" in flags or bool(
        flags.strip() and not flags.lstrip().startswith("-")
    )


def prefer_wide_vectors_on_cpu(cpuinfo: str = "/proc/cpuinfo") -> bool:
    """On an x86 CPU with AVX-512, let XLA's CPU code use 512-bit vectors:
    ``--xla_cpu_prefer_vector_width=512`` appended to ``XLA_FLAGS``.

    XLA tells LLVM to prefer 256-bit vectors by default (512-bit ones
    lower the clock of some older Intel CPUs), so the planner's elementwise
    loops over the sample clouds ran at half the width this host has: on a
    2-core AMD EPYC with AVX-512, ``jaxplan sweep`` of bench.yaml ×1.34
    (issue 24, docs/scaling.md). The results move in their last bits, as
    any change of XLA's code generation (paired campaigns in
    docs/scaling.md).

    Called on importing jaxplan, before JAX's backend exists (XLA reads
    ``XLA_FLAGS`` when it starts); it does nothing once the backend is up
    (the cache keys read ``XLA_FLAGS``, which must say what compiled),
    where ``XLA_FLAGS`` already sets a vector width (the user's choice
    wins: ``--xla_cpu_prefer_vector_width=256`` restores XLA's default) or
    names a flags file, or without AVX-512 in ``/proc/cpuinfo`` (so only
    on Linux). Child processes inherit it; Dask workers are checked to
    compile with the driver's flags (``codegen_flags``,
    ``executors.dask``). Returns whether it set the flag."""
    import os

    flags = os.environ.get("XLA_FLAGS", "")
    if _width_is_set(flags) or not _has_avx512(cpuinfo):
        return False
    try:
        from jax._src import xla_bridge

        if xla_bridge.backends_are_initialized():
            return False
    except (ImportError, AttributeError):  # cannot tell: leave XLA as it is
        return False
    os.environ["XLA_FLAGS"] = f"{flags} {VECTOR_WIDTH_FLAG}".strip()
    return True


def explicit_xla_flags(flags: str | None = None) -> str:
    """``XLA_FLAGS`` (default: this process's) with XLA's default vector
    width (256) written out where none is given: the same compilation,
    said so that jaxplan's import leaves it as it is (a Dask worker started
    with it compiles as its driver did). A flags file is left as it is."""
    import os

    flags = os.environ.get("XLA_FLAGS", "") if flags is None else flags
    if _width_is_set(flags):
        return flags
    return f"{flags} --xla_cpu_prefer_vector_width=256".strip()


def codegen_flags(flags: str | None = None) -> str:
    """``explicit_xla_flags`` as a key of what XLA compiles with, its words
    sorted: two processes compile alike exactly when their keys are equal
    (a Dask worker and its driver)."""
    return " ".join(sorted(explicit_xla_flags(flags).split()))
