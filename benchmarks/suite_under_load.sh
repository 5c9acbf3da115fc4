#!/usr/bin/env bash
# make test N times in a row in a clean clone of COMMIT, with one busy-loop process at nice 0
# (issue 12: the suite 10 times with one core busy). Usage:
#   benchmarks/suite_under_load.sh COMMIT [N] [OUT]
# Each run's log and a summary line (exit code, wall time, the VM's steal share, pytest's
# last line) go to OUT (default out/bench/suite_<COMMIT>/). The clone reuses this checkout's
# .venv (bootstrap once with make bootstrap); it builds its own install/.
set -u
commit=$1
runs=${2:-10}
repo=$(cd "$(dirname "$0")/.." && pwd)
out=${3:-$repo/out/bench/suite_$commit}
work=$(mktemp -d /tmp/suite_under_load.XXXXXX)
mkdir -p "$out"
git clone -q "$repo" "$work/clone" && cd "$work/clone" && git checkout -q "$commit" || exit 1
ln -s "$repo/.venv" .venv
python3 -c 'while True: pass' &
busy=$!
trap 'kill $busy 2>/dev/null' EXIT
steal() { awk '/^cpu /{print $9, $2+$3+$4+$5+$6+$7+$8+$9}' /proc/stat; }
for i in $(seq "$runs"); do
    read -r s0 t0 < <(steal)
    start=$(date +%s)
    make test > "$out/run$i.log" 2>&1
    rc=$?
    read -r s1 t1 < <(steal)
    share=$(awk -v a=$((s1 - s0)) -v b=$((t1 - t0)) 'BEGIN { printf "%.2f%%", 100 * a / b }')
    last=$(grep -E '^=+ .* in [0-9.]+s' "$out/run$i.log" | tail -1)
    echo "run $i exit $rc $(($(date +%s) - start)) s steal $share | $last" | tee -a "$out/summary.txt"
done
