#!/usr/bin/env python3
"""The target track's height error against the target's elevation seen from the vehicle.

Reads the trajectory.csv files that `flytrap-mission --out DIR` writes and prints, per 15-degree
bin of elevation (the target above the vehicle: positive), the number of samples whose track is
valid with a sigma under 1 m (what the keep-out trusts, TargetKeepOut::Settings::trust_sigma) and the 10th, 50th and 90th percentiles of its height minus the truth (`tez - tz`).

usage: scripts/track_height_error.py DIR/trajectory.csv [...]
"""
import csv
import math
import statistics
import sys


TRUST_SIGMA = 1.0


def main(paths):
    if not paths:
        sys.exit(__doc__)
    bins = {}
    for path in paths:
        with open(path, newline="") as f:
            for row in csv.DictReader(f):
                tez, tsig = float(row["tez"]), float(row["tsig"])
                if math.isnan(tez) or not tsig < TRUST_SIGMA:
                    continue
                dz = float(row["tz"]) - float(row["z"])
                dh = math.hypot(float(row["tx"]) - float(row["x"]), float(row["ty"]) - float(row["y"]))
                lo = 15 * math.floor(math.degrees(math.atan2(dz, dh)) / 15)
                bins.setdefault(lo, []).append(tez - float(row["tz"]))
    print(f"{len(paths)} files")
    print("| elevation | samples | p10 error | median error | p90 error |")
    print("|---|---|---|---|---|")
    for lo in sorted(bins):
        e = sorted(bins[lo])
        p = lambda q: e[int(q * (len(e) - 1))]
        print(f"| {lo}-{lo + 15} deg | {len(e)} | {p(0.1):+.2f} m | {statistics.median(e):+.2f} m | {p(0.9):+.2f} m |")


if __name__ == "__main__":
    main(sys.argv[1:])
