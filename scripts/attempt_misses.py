#!/usr/bin/env python3
"""What a campaign's catch attempts are made of, by how close the ball came.

Reads the JSON that `flytrap-mission --trials N --json` prints and groups the attempt records
(`per_trial[].attempt_log`) into caught and missed by < 0.3, 0.3-0.6, 0.6-2 and > 2 m (closest
ball distance to the cage centre); prints medians of the duration, the ball estimate's age, the
target's acceleration at the start and its maximum, the plan error and the reference lag along
the ball's motion, and the estimate's vertical error. Catches just after a missed pass (end
reason `caught_after_pass`: a record without a flight of its own) are counted apart; campaigns
flown before the twentieth session have no record for them (fewer records than attempts).

usage: scripts/attempt_misses.py CAMPAIGN.json [...]
"""
import json
import statistics
import sys


def median(values):
    v = [x for x in values if x is not None]
    return f"{statistics.median(v):.2f}" if v else "-"


def along(record, key, i):
    v = record.get(key)
    return None if v is None or v[i] is None else abs(v[i])


def main(paths):
    if not paths:
        sys.exit(__doc__)
    records, counted = [], 0
    for path in paths:
        with open(path) as f:
            for trial in json.load(f)["per_trial"]:
                records += trial["attempt_log"]
                counted += trial["attempts"]
    after_pass = [r for r in records if r.get("end_reason") == "caught_after_pass"]
    records = [r for r in records if r.get("end_reason") != "caught_after_pass"]
    groups = [
        ("caught", lambda a: a["caught"]),
        ("missed by < 0.3 m", lambda a: not a["caught"] and a["min_ball_distance_m"] < 0.3),
        ("missed by 0.3-0.6 m", lambda a: not a["caught"] and 0.3 <= a["min_ball_distance_m"] < 0.6),
        ("missed by 0.6-2 m", lambda a: not a["caught"] and 0.6 <= a["min_ball_distance_m"] < 2),
        ("missed by > 2 m", lambda a: not a["caught"] and a["min_ball_distance_m"] >= 2),
    ]
    print(f"{len(records) + len(after_pass)} attempt records ({len(after_pass)} of them catches just after "
          f"a missed pass, not in the table), {counted} attempts counted")
    print("| attempts | n | duration [s] | ball estimate age [s] | target accel, start / max | "
          "plan error along | reference lag along | estimate error, vertical |")
    print("|---|---|---|---|---|---|---|---|")
    for name, keep in groups:
        a = [r for r in records if keep(r)]
        print(f"| {name} | {len(a)} | {median([r['end_s'] - r['start_s'] for r in a])} | "
              f"{median([r['estimate_age_s'] for r in a])} | "
              f"{median([r['start_target_accel_mps2'] for r in a])} / {median([r['max_target_accel_mps2'] for r in a])} | "
              f"{median([along(r, 'plan_error_along_cross_vertical_m', 0) for r in a])} | "
              f"{median([along(r, 'reference_lag_along_cross_vertical_m', 0) for r in a])} | "
              f"{median([along(r, 'estimate_error_along_cross_vertical_m', 2) for r in a])} |")


if __name__ == "__main__":
    main(sys.argv[1:])
