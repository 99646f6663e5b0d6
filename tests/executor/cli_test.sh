#!/usr/bin/env bash
# Checks the `shelly` command line: exit codes (0 ok, 1 expected failure, 2 usage, 3 input)
# and that error messages name what is wrong.
set -u
SHELLY="$1"
fails=0
expect() {  # expect CODE PATTERN -- ARGS...
  local code="$1" pattern="$2"; shift 3
  local out rc
  out=$("$SHELLY" "$@" 2>&1); rc=$?
  if [ "$rc" != "$code" ] || ! grep -q -- "$pattern" <<<"$out"; then
    echo "FAIL: shelly $* -> rc $rc (want $code), output:"; echo "$out"; fails=$((fails + 1))
  else
    echo "ok: shelly $* -> $rc"
  fi
}
expect 0 "usage: shelly" -- help
expect 2 "usage: shelly" --
expect 2 "unknown command 'frobnicate'" -- frobnicate
expect 0 "ALIGNAXIS" -- ik --help
expect 0 "converged" -- ik --xyz 0.30 -0.25 0.80 --rpy 0 1.5708 0
expect 0 '"status": "converged"' -- ik --xyz 0.30 -0.25 0.80 --json
expect 0 "converged" -- ik --align 0 0 1 --to 1 0 0
expect 0 "converged" -- ik --advance 0 0 1 --distance 0.02
expect 1 "budget_exhausted" -- ik --xyz 3 0 0 --timeout 0.01
expect 2 "--xyz\[1\]: 'abc' is not a number" -- ik --xyz 0.3 abc 0.8
expect 2 "--xyz needs 3 value" -- ik --xyz 0.3
expect 2 "exactly one target" -- ik
expect 2 "unknown or misplaced argument '--bogus'" -- ik --xyz 0.3 -0.2 0.8 --bogus
expect 2 "not one of right_arm" -- ik --chain tail --xyz 0.3 -0.2 0.8
expect 3 "unknown link 'nolink'" -- ik --root base_link --tip nolink --xyz 0.3 -0.2 0.8
expect 3 "cannot open URDF file '/nonexistent.urdf'" -- ik --urdf /nonexistent.urdf --xyz 0.3 -0.2 0.8
expect 3 "seed\[3\] (rightElbow)" -- ik --xyz 0.3 -0.2 0.8 --seed-config 0,0,0,-1,0,0,0
expect 3 "target.direction is zero" -- ik --align 0 0 1 --to 0 0 0
expect 3 "target.weights\[0\]" -- ik --xyz 0.3 -0.2 0.8 --weights 2 1 1 0 0 0
expect 0 "grabPositionHandR in base_link" -- fk
# The benchmark's exit code says whether the speed goal was met (0) or missed (1); a test must
# not depend on speed, so only the report's shape is checked here.
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
out=$("$SHELLY" bench ik --samples 20 --json --plot "$tmp/ik.png" 2>&1); rc=$?
if [ ! -s "$tmp/ik.png" ] || [ "$(head -c 4 "$tmp/ik.png" | tail -c 3)" != "PNG" ]; then
  echo "FAIL: bench ik did not write a PNG"; fails=$((fails + 1))
fi
if [ "$rc" -gt 1 ] || ! grep -q '"kdl_nr_jl": {"samples": 20, "success_rate"' <<<"$out" \
   || ! grep -q '"shelly": {"samples": 20, "success_rate": 1,' <<<"$out"; then
  echo "FAIL: shelly bench ik --samples 20 --json -> rc $rc:"; echo "$out"; fails=$((fails + 1))
else
  echo "ok: shelly bench ik --samples 20 --json -> $rc"
fi
expect 2 "--samples: 0 is below the minimum 1" -- bench ik --samples 0
expect 3 "cannot write PNG '/nonexistent/dir/x.png'" -- bench ik --samples 2 --plot /nonexistent/dir/x.png
out=$("$SHELLY" bench collision --samples 50 --json 2>&1); rc=$?
if [ "$rc" -gt 1 ] || ! grep -q '"self_us": .*"scene_us": .*"octomap_us": .*"mismatches": 0' <<<"$out"; then
  echo "FAIL: shelly bench collision --samples 50 --json -> rc $rc:"; echo "$out"; fails=$((fails + 1))
else
  echo "ok: shelly bench collision --json -> $rc"
fi
expect 0 "allowed pairs" -- acm --samples 50 --margin 0.01 --out "$tmp/x.acm" --allow rightFinger1_link hand_tag_plate
expect 3 "unknown link 'nolink'" -- acm --samples 5 --out "$tmp/y.acm" --allow nolink base_link
expect 2 "unknown benchmark 'planning'" -- bench planning
expect 0 "free: distance" -- check
expect 1 "in collision" -- check --config 0,-1.5,0,2.5,0,0,0
expect 3 "cannot open ACM file '/nonexistent.acm'" -- check --acm /nonexistent.acm
expect 0 "sim/0001.{depth.png" -- simulate "$tmp/sim" --frames 2 --seed 1
expect 0 "cup: centre" -- map "$tmp/sim"
[ -s "$tmp/sim/map.bt" ] || { echo "FAIL: map.bt missing"; fails=$((fails + 1)); }
expect 0 "tag36h11 id 25" -- tag "$tmp/sim/0000.color.png"
expect 0 '"id": 25' -- tag "$tmp/sim/0000.color.png" --json
expect 3 "cannot be read" -- tag /nonexistent.png
expect 2 "missing IMAGE" -- tag
expect 3 "no NNNN.depth.png frames" -- map "$tmp"
expect 3 "frames directory '/nonexistent_frames' does not exist" -- map /nonexistent_frames
expect 3 "field 'fx'" -- map "$tmp/sim" --fx -5
out=$("$SHELLY" bench perception --frames 1 --json --plot "$tmp/p.png" 2>&1); rc=$?
[ -s "$tmp/p.png" ] || { echo "FAIL: bench perception wrote no PNG"; fails=$((fails + 1)); }
if [ "$rc" -gt 1 ] || ! grep -q '"insert_ms": .*"self_filter_ms": .*"leak_rate": .*"cup_error_mm": .*"tag_error_mm": .*"tag_error_rad"' <<<"$out"; then
  echo "FAIL: shelly bench perception --frames 1 --json -> rc $rc:"; echo "$out"; fails=$((fails + 1))
else
  echo "ok: shelly bench perception --json -> $rc"
fi
echo "$fails failed"
[ "$fails" -eq 0 ]
