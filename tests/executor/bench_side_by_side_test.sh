#!/usr/bin/env bash
# `shelly bench collision` processes side by side (as ctest -j runs them): each writes its table
# mesh to a file of its own in TMPDIR (shelly_bench_table_PID.stl) and removes it once loaded,
# so none reads another's half-written mesh (before 963d868 the fixed name
# /tmp/shelly_bench_table.stl gave "mesh file could not be read: File is empty", exit 3).
# Checks: every process exits 0 or 1 with its JSON (50 samples, 0 mismatches), and TMPDIR holds
# no table mesh afterwards.
# Usage: bench_side_by_side_test.sh PATH/TO/shelly [PROCESSES]
set -u
SHELLY="$1"
N="${2:-3}"
dir=$(mktemp -d); trap 'rm -rf "$dir"' EXIT
fails=0
fail() { echo "FAIL: $*"; fails=$((fails + 1)); }
pids=()
for i in $(seq 1 "$N"); do
  TMPDIR="$dir" "$SHELLY" bench collision --samples 50 --seed "$i" --json \
      >"$dir/out$i.json" 2>"$dir/err$i.txt" &
  pids+=($!)
done
for i in $(seq 1 "$N"); do
  wait "${pids[$((i - 1))]}"; rc=$?
  if [ "$rc" -gt 1 ]; then
    fail "process $i (seed $i) -> rc $rc:"; cat "$dir/err$i.txt"; continue
  fi
  if ! python3 -c '
import json, sys
j = json.load(open(sys.argv[1]))
assert j["samples"] == 50 and j["mismatches"] == 0 and j["precheck_mismatches"] == 0, j
' "$dir/out$i.json"; then
    fail "process $i (seed $i) -> rc $rc, JSON invalid or wrong:"; head -c 400 "$dir/out$i.json"; echo
  else
    echo "ok: process $i (seed $i) -> rc $rc with its JSON"
  fi
done
left=$(find "$dir" -name 'shelly_bench_table*' -printf '%f\n')
if [ -n "$left" ]; then
  fail "table mesh files left in TMPDIR: $left"
else
  echo "ok: no table mesh left in TMPDIR"
fi
rm -f "$dir"/out*.json "$dir"/err*.txt
others=$(find "$dir" -mindepth 1 -printf '%f\n')
[ -z "$others" ] || fail "files left in TMPDIR: $others"
if [ "$fails" -gt 0 ]; then echo "$fails check(s) failed"; exit 1; fi
echo "all checks passed"
