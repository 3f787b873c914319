"""``jaxplan sensitivity``'s derivatives against central finite differences
of the same campaign metrics, on a whole campaign (issue 13).

For each key: the campaign metric (the mean over rows 0 .. n-1) at θ ± h,
h = rel · θ, for two relative steps; prints the AD derivative, the FD one
and their relative difference per metric.

    python benchmarks/sensitivity_fd.py campaigns/envisat.yaml 200 guidance.k_p chaser.f_max guidance.station
"""

import sys
import time

import numpy as np

from jaxplan import enable_compile_cache, enable_x64

enable_x64()
enable_compile_cache()

from jaxplan import sensitivity as S  # noqa: E402
from jaxplan.campaign import load_campaign  # noqa: E402


def main() -> None:
    camp = load_campaign(sys.argv[1])
    n, keys = int(sys.argv[2]), sys.argv[3:]
    t = time.perf_counter()
    r = S.sensitivity(camp, keys, n)
    print(f"sensitivity over {n} scenarios in {time.perf_counter() - t:.1f} s (incl. compiling)")
    print(S.table(r, camp))
    th = r.theta
    for i, k in enumerate(keys):
        for rel in (1e-4, 1e-6):
            h = rel * th[i]
            tp, tm = th.copy(), th.copy()
            tp[i] += h
            tm[i] -= h
            fp = S.campaign_metric(S.metrics(camp, keys, n, tp))
            fm = S.campaign_metric(S.metrics(camp, keys, n, tm))
            fd = (fp - fm) / (2 * h)
            err = np.abs(fd - r.deriv[:, i]) / np.maximum(np.abs(fd), 1e-12)
            print(f"{k} rel step {rel:g}: AD {r.deriv[:, i]} FD {fd} relative difference {err}")


if __name__ == "__main__":
    main()
