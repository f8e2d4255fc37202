#!/bin/sh
# Plot a planned path around a moving target (docs/img/chomp_moving_target.png).
#   examples/plan/plot_moving_target.sh <path/to/flytrap-plan> [output.png]
# Runs flytrap-plan on examples/plan/moving_target.json, writes gnuplot data with --dat and
# draws the top view: straight line, CHOMP path, trajectory, and the target's body (physical
# radius) at six times along the flight, coloured by time.
set -e
here=$(cd "$(dirname "$0")" && pwd)
app=${1:?usage: plot_moving_target.sh <flytrap-plan> [output.png]}
out=${2:-$here/../../docs/img/chomp_moving_target.png}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
"$app" "$here/moving_target.json" --dat "$tmp/mt" > "$tmp/result.json" || true
grep -q '"status": "ok"' "$tmp/result.json" || { echo "planner did not return ok" >&2; cat "$tmp/result.json" >&2; exit 1; }
gnuplot -e "dir='$tmp'; out='$out'" "$here/plot_moving_target.gp"
echo "wrote $out"
