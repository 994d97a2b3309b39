#!/bin/bash
# The main job (dualarm run experiments/paper_table1.yaml) timed side by side in two checkouts, alternating, so
# that a machine's drift hits both alike; each with its own venv (.venv) and its own FMU and library cache
# (DUALARM_CACHE_DIR: one shared cache would rebuild the FMU at every switch), warmed by one untimed run.
#
#   bash runner/dualarm/benchmarks/side_by_side.sh BASE [CHECKOUT] [N] [FILE]
#
# BASE: the checkout to compare with (e.g. `git worktree add ../base 7897653`, then a venv there:
# `python3 -m venv .venv && .venv/bin/pip install -e '.[test]'`); CHECKOUT: default this one; N runs each (5);
# FILE: the experiment CHECKOUT runs (default its own experiments/paper_table1.yaml; BASE always runs its own).
# Prints wall, user and sys seconds per run, then the medians and their ratio (CHECKOUT / BASE).
set -u
base=$(cd "$1" && pwd); here=$(cd "${2:-$(dirname "$0")/../../..}" && pwd); n=${3:-5}
file=${4:-experiments/paper_table1.yaml}
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
run() {  # side, checkout, file, out folder
  ( cd "$2" && DUALARM_CACHE_DIR="$out/cache-$1" /usr/bin/time -f "$1 %e %U %S" .venv/bin/dualarm run "$3" \
      --out "$4" >/dev/null 2>"$out/err" ) || { echo "$1 failed:"; cat "$out/err"; exit 1; }
}
run base "$base" experiments/paper_table1.yaml "$out/warm-base"
run this "$here" "$file" "$out/warm-this"
for i in $(seq 1 "$n"); do
  for side in base this; do
    rm -rf "$out/$side"
    if [ $side = base ]; then run base "$base" experiments/paper_table1.yaml "$out/$side"
    else run this "$here" "$file" "$out/$side"; fi
    tail -1 "$out/err" | tee -a "$out/times" | tr '\n' ' '; echo "load $(cut -d' ' -f1 /proc/loadavg)"
  done
done
python3 - "$out/times" <<'PY'
import statistics, sys
rows = [line.split() for line in open(sys.argv[1])]
wall = {s: statistics.median(float(r[1]) for r in rows if r[0] == s) for s in ("base", "this")}
cpu = {s: statistics.median(float(r[2]) + float(r[3]) for r in rows if r[0] == s) for s in ("base", "this")}
print(f"median wall: base {wall['base']:.2f} s, this {wall['this']:.2f} s, ratio {wall['this'] / wall['base']:.2f}")
print(f"median CPU (user + sys): base {cpu['base']:.2f} s, this {cpu['this']:.2f} s")
PY
