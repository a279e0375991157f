"""The LPs `lp_export` wrote, solved by SciPy's HiGHS (linprog, method
"highs": dual simplex or interior point, HiGHS's choice), against qsweep's
fast path on the same LPs.

    cargo run --release --example lp_export -- sweeps/mass_spring.toml 28 /tmp/ms.jsonl
    python3 probes/highs_compare.py /tmp/ms.jsonl

Prints the median time per LP of each (HiGHS: linprog alone, the arrays
built beforehand; qsweep: grid point to certified answer, one thread) and
the largest relative difference of gamma.
"""
import json
import sys
import time

import numpy as np
from scipy.optimize import linprog

path = sys.argv[1] if len(sys.argv) > 1 else "/tmp/lps.jsonl"
highs, ours, worst, n = [], [], 0.0, 0
for line in open(path):
    lp = json.loads(line)
    k = lp["n_var"]
    a = np.array(lp["a"]).reshape(-1, k)
    b = np.array(lp["b"])
    c = np.zeros(k)
    c[-1] = 1.0
    t = time.perf_counter()
    r = linprog(c, A_ub=a, b_ub=b, bounds=[(None, None)] * k, method="highs")
    highs.append(time.perf_counter() - t)
    ours.append(lp["seconds"])
    if r.status == 0 and lp["gamma"] is not None:
        worst = max(worst, abs(r.fun - lp["gamma"]) / max(abs(lp["gamma"]), 1.0))
    n += 1
h, q = np.median(highs), np.median(ours)
print(f"{path}: {n} LPs; median HiGHS {1e3 * h:.3f} ms, qsweep fast {1e3 * q:.3f} ms "
      f"({h / q:.1f}x); largest relative gamma difference {worst:.1e}")
