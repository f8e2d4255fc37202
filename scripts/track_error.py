#!/usr/bin/env python3
"""Is the target track's sigma honest? Its 3-D error against the truth, per sigma bin.

Reads the trajectory.csv files that `flytrap-mission --out DIR` writes. For every sample with a
valid track (`tex` not NaN), the error is |(tex, tey, tez) - (tx, ty, tz)|, grouped by the
track's own sigma (`tsig`). A track whose sigma is under 1 m is what the path learners, the
keep-out and the box association trust, so its p99 should be a few metres at most; the
twenty-first session found p90 15 m, p99 41 m there before only box-ranged detections fed the
track (docs/results.md).

The last columns normalise each error by its own sigma. `tsig` is the largest axis's sigma: for
an honest Gaussian track, error / sigma is distributed as chi with 3 degrees of freedom when all
three axes are that uncertain (p50 1.54, p90 2.50, p99 3.37), and is smaller when the others
are less uncertain.

usage: scripts/track_error.py DIR/trajectory.csv [...]
"""
import csv
import math
import sys

BINS = [(0.0, 0.5), (0.5, 1.0), (1.0, 2.0), (2.0, math.inf)]
FAR = 4.0  # [m] a "confidently wrong" sample: sigma under 1 m, error over this


def percentile(sorted_values, q):
    return sorted_values[int(q * (len(sorted_values) - 1))]


def main(paths):
    if not paths:
        sys.exit(__doc__)
    errors = {b: [] for b in BINS}
    ratios = {b: [] for b in BINS}
    wrong = 0
    for path in paths:
        with open(path, newline="") as f:
            for row in csv.DictReader(f):
                est = [float(row[k]) for k in ("tex", "tey", "tez")]
                sigma = float(row["tsig"])
                if any(math.isnan(v) for v in est) or math.isnan(sigma):
                    continue
                err = math.dist(est, [float(row[k]) for k in ("tx", "ty", "tz")])
                for lo, hi in BINS:
                    if lo <= sigma < hi:
                        errors[(lo, hi)].append(err)
                        ratios[(lo, hi)].append(err / sigma if sigma > 0 else math.inf)
                if sigma < 1.0 and err > FAR:
                    wrong += 1
    print(f"{len(paths)} files")
    print("| track sigma | samples | p50 error | p90 error | p99 error | max error | error / sigma p50, p90, p99 |")
    print("|---|---|---|---|---|---|---|")
    for lo, hi in BINS:
        e = sorted(errors[(lo, hi)])
        if not e:
            print(f"| {lo:g}-{hi:g} m | 0 | | | | | |")
            continue
        cells = " | ".join(f"{percentile(e, q):.2f} m" for q in (0.5, 0.9, 0.99))
        r = sorted(ratios[(lo, hi)])
        norm = ", ".join(f"{percentile(r, q):.2f}" for q in (0.5, 0.9, 0.99))
        print(f"| {lo:g}-{hi:g} m | {len(e)} | {cells} | {e[-1]:.2f} m | {norm} |")
    print(f"samples with sigma under 1 m and an error over {FAR:g} m: {wrong}")


if __name__ == "__main__":
    main(sys.argv[1:])
