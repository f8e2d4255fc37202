#!/usr/bin/env python3
"""How well the chase's turn trend (TargetTurnTrend, mission/learned_path.hpp) tells a coming turn,
offline from `flytrap-mission --out DIR` logs.

For every other 20 Hz row in FOLLOW_SHORT_RANGE with a trusted target track (tsig < 1 m), the
logged target velocity estimate (tvx, tvy) over the last W seconds is fitted by a quadratic in
time; its normal acceleration a_n and rate j_n give the forecast max(|a_n|, |a_n + 3 j_n|). The
truth is the target's true horizontal acceleration (second differences of tx, ty): its peak over
the next 3 s, and its value now. Prints, per window and threshold, the fraction of "turn coming"
moments (true peak > 3.5 m/s^2, now < 3) and of straight ones (peak < 2.5) that the forecast
flags, and for comparison the current estimated acceleration alone.

The twentieth session's figures (docs/results.md) come from the chase with the guard off:
  for s in $(seq 311 320); do flytrap-mission --seed $s --target-speed 8 --wind light \
      --duration 150 --strategy chase --set guidance.catch_turn_horizon=0 --out off_c$s --quiet; done
  scripts/turn_forecast_offline.py off_c3*

usage: scripts/turn_forecast_offline.py OUT_DIR [...]
"""
import bisect
import csv
import math
import sys

HORIZON = 3.0


def quadfit(tt, yy):
    """Least squares y = c0 + c1 t + c2 t^2 / 2 (normal equations, Gaussian elimination)."""
    A = [[0.0] * 3 for _ in range(3)]
    b = [0.0] * 3
    for t, y in zip(tt, yy):
        phi = (1.0, t, 0.5 * t * t)
        for i in range(3):
            b[i] += phi[i] * y
            for j in range(3):
                A[i][j] += phi[i] * phi[j]
    M = [A[i] + [b[i]] for i in range(3)]
    for c in range(3):
        p = max(range(c, 3), key=lambda r: abs(M[r][c]))
        M[c], M[p] = M[p], M[c]
        for r in range(3):
            if r != c:
                f = M[r][c] / M[c][c]
                for k in range(c, 4):
                    M[r][k] -= f * M[c][k]
    return [M[i][3] / M[i][i] for i in range(3)]


def samples(path):
    rows = list(csv.DictReader(open(path + "/trajectory.csv")))
    t = [float(r["t"]) for r in rows]
    n = len(t)
    tx = [(float(r["tx"]), float(r["ty"])) for r in rows]
    tv = [(float(r["tvx"]), float(r["tvy"])) for r in rows]
    sig = [float(r["tsig"]) if r["tsig"] != "nan" else 1e9 for r in rows]
    dt, k = (t[-1] - t[0]) / (n - 1), 2
    at, amag = [], []
    for i in range(2 * k, n - 2 * k):
        ax = (tx[i + 2 * k][0] - 2 * tx[i][0] + tx[i - 2 * k][0]) / (2 * k * dt) ** 2
        ay = (tx[i + 2 * k][1] - 2 * tx[i][1] + tx[i - 2 * k][1]) / (2 * k * dt) ** 2
        at.append(t[i])
        amag.append(math.hypot(ax, ay))
    out = []
    for i in range(0, n, 2):
        if rows[i]["state"] != "FOLLOW_SHORT_RANGE" or sig[i] > 1:
            continue
        a, b = bisect.bisect_left(at, t[i]), bisect.bisect_right(at, t[i] + HORIZON)
        if b <= a:
            continue
        peak, now = max(amag[a:b]), amag[min(a, len(amag) - 1)]
        forecast = {}
        for w in (1.0, 2.0, 3.0):
            idx = [j for j in range(max(0, i - int(w / dt) - 1), i + 1) if t[j] > t[i] - w and sig[j] < 1]
            if len(idx) < 0.8 * w / dt:
                continue
            tt = [t[j] - t[i] for j in idx]
            cx, cy = quadfit(tt, [tv[j][0] for j in idx]), quadfit(tt, [tv[j][1] for j in idx])
            speed = math.hypot(cx[0], cy[0])
            if speed < 2:
                continue
            nx, ny = -cy[0] / speed, cx[0] / speed
            a_n, j_n = cx[1] * nx + cy[1] * ny, cx[2] * nx + cy[2] * ny
            forecast[w] = (abs(a_n), max(abs(a_n), abs(a_n + j_n * HORIZON)))
        out.append((now, peak, forecast))
    return out


def main(paths):
    if not paths:
        sys.exit(__doc__)
    res = [s for p in paths for s in samples(p)]
    mean = lambda v: sum(v) / max(1, len(v))
    print(f"{len(res)} moments from {len(paths)} logs")
    for w in (1.0, 2.0, 3.0):
        rows = [(now, peak, f[w]) for now, peak, f in res if w in f]
        turn = [r for r in rows if r[1] > 3.5 and r[0] < 3.0]
        straight = [r for r in rows if r[1] < 2.5]
        for thr in (3.0, 3.5, 4.0):
            print(f"window {w} s, threshold {thr}: turn coming ({len(turn)}) flagged "
                  f"{mean([r[2][1] > thr for r in turn]):.2f} (current acceleration alone "
                  f"{mean([r[2][0] > thr for r in turn]):.2f}); straight ({len(straight)}) flagged "
                  f"{mean([r[2][1] > thr for r in straight]):.2f}")


if __name__ == "__main__":
    main(sys.argv[1:])
