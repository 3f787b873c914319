"""scipy's CARE solver, the tests' independent reference, made robust.

``scipy.linalg.solve_continuous_are`` balances the Hamiltonian pencil first.
On some machines (seen on this workplace's AMD EPYC hosts with scipy 1.17.0
and 1.17.1) the QZ reordering after balancing fails for the CW plant with
the seed's weights at d0 = 100 m ("Reordering of (A, B) failed ... very
ill-conditioned"), where other machines solve it. The same solver without
balancing then gives the stabilising solution; the tests compare with it to
the same tolerance (``benchmarks/numpy_ref.py`` does the same).
"""

from scipy.linalg import solve_continuous_are as _care


def solve_continuous_are(A, B, Q, R):
    try:
        return _care(A, B, Q, R)
    except ValueError:  # QZ reordering after balancing failed: solve unbalanced
        return _care(A, B, Q, R, balanced=False)
