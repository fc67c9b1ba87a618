"""jaxtrack.care against scipy.linalg.solve_continuous_are on every CAREX example in SciPy's test
list; prints a table and writes benchmarks/results/carex.json.

    python benchmarks/carex.py            # all 20 examples (n = 100 takes a minute or two)
    python benchmarks/carex.py --quick    # n < 60 only

The examples (Abels & Benner's CAREX collection, default parameters) are those of
tests/test_riccati.py, which builds them as SciPy's own test-suite does. Per example: the
relative residual ||A^T P + P A - P G P + Q||_F / (2 ||A^T P||_F + ||P G P||_F + ||Q||_F) of
both solutions (P G P formed as Y^T Y, Y = (B L^-T)^T P, R = L L^T), the largest real part of
the closed-loop eigenvalues, ||P - P_scipy||_F / ||P||_F, and care's time (first call,
compilation included), or care's error when it refuses the example.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import jax
import numpy as np
import scipy.linalg as sl

jax.config.update("jax_enable_x64", True)
ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "tests")]

from test_riccati import _carex, _closed_loop, _rel_residual  # noqa: E402

import jaxtrack as jt  # noqa: E402

SCIPY_KNOWN_FAILURES = (7, 12, 17, 19, 20)  # "Bad residual accuracy" in SciPy's test list


def measure(k: int) -> dict:
    A, B, Q, R = _carex(k)
    w = np.linalg.eigvalsh(Q)
    row = {
        "example": k,
        "n": A.shape[0],
        "m": B.shape[1],
        "Q_eigenvalue_range": [float(w[0]), float(w[-1])],
        "scipy_known_failure": k in SCIPY_KNOWN_FAILURES,
    }
    P_scipy = sl.solve_continuous_are(A, B, Q, R)
    row["scipy_residual"] = float(_rel_residual(A, B, Q, R, P_scipy))
    row["scipy_abscissa"] = float(np.max(np.linalg.eigvals(_closed_loop(A, B, R, P_scipy)).real))
    t0 = time.perf_counter()
    try:
        P = np.asarray(jt.care(A, B, Q, R))
    except jt.RiccatiError as e:
        row["care_error"] = str(e)
        return row
    row["care_seconds"] = time.perf_counter() - t0
    row["care_residual"] = float(_rel_residual(A, B, Q, R, P))
    row["care_abscissa"] = float(np.max(np.linalg.eigvals(_closed_loop(A, B, R, P)).real))
    row["relative_difference"] = float(np.linalg.norm(P - P_scipy) / np.linalg.norm(P))
    return row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="only the examples with n < 60")
    args = parser.parse_args()
    rows = []
    print(
        f"{'#':>3} {'n':>4} {'Q':>6} {'care res':>9} {'scipy res':>9} {'care abs':>10} "
        f"{'scipy abs':>10} {'|dP|/|P|':>9} {'time':>6}"
    )
    for k in range(1, 21):
        if args.quick and _carex(k)[0].shape[0] >= 60:
            continue
        row = measure(k)
        rows.append(row)
        lo, hi = row["Q_eigenvalue_range"]
        inertia = "indef" if lo < -1e-10 * max(-lo, hi) else "psd"  # lqr's test
        head = f"{k:>3} {row['n']:>4} {inertia:>6}"
        if "care_error" in row:
            print(
                f"{head} {'flagged':>9} {row['scipy_residual']:9.1e} {'':>10} "
                f"{row['scipy_abscissa']:10.2e}   care: {row['care_error'][:60]}..."
            )
        else:
            print(
                f"{head} {row['care_residual']:9.1e} {row['scipy_residual']:9.1e} "
                f"{row['care_abscissa']:10.2e} {row['scipy_abscissa']:10.2e} "
                f"{row['relative_difference']:9.1e} {row['care_seconds']:5.1f}s"
            )
    if not args.quick:
        out = ROOT / "benchmarks" / "results" / "carex.json"
        tmp = out.with_suffix(".json.tmp")
        tmp.write_text(json.dumps(rows, indent=1) + "\n")
        tmp.replace(out)  # never a half-written results file
        print(f"wrote {out.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
