#!/usr/bin/env bash
# `shelly view` on the command line: a page is written (with --json's figures), and bad input
# exits 3 (or 2 for a flag) with a message naming the file:line:column, file or flag.
# Usage: view_cli_test.sh PATH/TO/shelly
set -u
SHELLY="$1"
fails=0
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
fail() { echo "FAIL: $*"; fails=$((fails + 1)); }

# check CODE PATTERN ARGS...: exit CODE and output (stdout + stderr) matching PATTERN (grep -E).
check() {
  local code="$1" pattern="$2"; shift 2
  local out rc
  out=$("$SHELLY" "$@" 2>&1); rc=$?
  if [ "$rc" != "$code" ] || ! grep -qE -- "$pattern" <<<"$out"; then
    fail "shelly $* -> rc $rc (want $code and /$pattern/), output:"; echo "$out"
  else
    echo "ok: shelly $* -> $rc"
  fi
}

joints="rightShoulder1,rightShoulder2,rightShoulder3,rightElbow,rightForeArm,rightWrist1,rightWrist2"
{ echo "t,$joints"; echo "0,-1.2,-0.2,0,1.0,0,0.3,0"; echo "2,-0.6,-0.4,0.3,1.4,0.2,0.1,0.2"; } >"$tmp/ok.csv"

check 0 "--trajectory" view --help
check 0 "wrote $tmp/a.html: [0-9.]+ MB, 61 frames at 30 Hz \(0.00-2.00 s\)" \
  view --trajectory "$tmp/ok.csv" --out "$tmp/a.html" --tabletop --camera --frames base_link,hand_tag \
  --event 1:grasp --cylinder cup 0.04 0.1 0.45 -0.25 0.8
[ -s "$tmp/a.html" ] || fail "no page written"
grep -q "<script id=\"data\"" "$tmp/a.html" || fail "the page has no data"
# Nothing is fetched: no script, link or image with a source (everything is inline).
if grep -qE '<(script|link|img)[^>]* (src|href)=' "$tmp/a.html"; then
  fail "the page loads a file"
fi
out=$("$SHELLY" view --trajectory "$tmp/ok.csv" --model-trajectory "$tmp/ok.csv" --rate 10 \
      --out "$tmp/b.html" --json 2>&1)
if python3 -c "import json,sys; j=json.loads(sys.argv[1]); assert j['frames'] == 21 and j['robots'] == 2 and j['bytes'] > 0, j" "$out"; then
  echo "ok: --json"
else
  fail "view --json: $out"
fi

# --world-urdf: the world robot from its own URDF (its arm 10 cm off), the model as the ghost.
URDF="$(cd "$(dirname "$0")/../../meshes/shelly" && pwd)/shelly.urdf"
WORLD_URDF="$tmp/world.urdf"
python3 - "$URDF" "$WORLD_URDF" <<'PY'
import os, re, sys
text = open(sys.argv[1]).read().replace('filename="', 'filename="' + os.path.dirname(sys.argv[1]) + '/')
j = text.index('<joint name="rightShoulder1"')
m = re.compile(r'<origin xyz="([^ ]+)').search(text, j)
text = text[:m.start(1)] + repr(float(m.group(1)) + 0.1) + text[m.end(1):]
open(sys.argv[2], 'w').write(text)
PY
out=$("$SHELLY" view --trajectory "$tmp/ok.csv" --model-trajectory "$tmp/ok.csv" --world-urdf "$WORLD_URDF" \
      --out "$tmp/w.html" --json 2>&1)
if python3 -c "import json,sys; j=json.loads(sys.argv[1]); assert j['robots'] == 2 and 0 < j['ghost_parts'] < j['robot_parts'], j" "$out"; then
  echo "ok: --world-urdf"
else
  fail "view --world-urdf: $out"
fi
check 2 "--world-urdf needs --trajectory" view --world-urdf "$WORLD_URDF" --out "$tmp/c.html"
check 3 "$tmp/none.urdf" view --trajectory "$tmp/ok.csv" --world-urdf "$tmp/none.urdf" --out "$tmp/c.html"

# shelly run --html: the default task's replay (exit 0 or 1: the run's own success); the page
# holds two robots (the world robot from its own meshes), the run's events on its clock and the
# mug, within 5 MB; or the run recorded no motion and says so.
TASK="$(cd "$(dirname "$0")/../../executor/tasks" && pwd)/grasp_mug.task"
out=$("$SHELLY" run "$TASK" --out "$tmp/run_out" --html "$tmp/run.html" 2>&1); rc=$?
if [ "$rc" -gt 1 ]; then
  fail "shelly run --html -> rc $rc:"; echo "$out"
elif grep -qE "replay: $tmp/run.html \([0-9.]+ MB, [0-9]+ frames at 30 Hz, [0-9]+ OctoMap cells\)" <<<"$out"; then
  if python3 - "$tmp/run.html" <<'PY'
import json, re, sys
page = open(sys.argv[1]).read()
d = json.loads(re.search(r'<script id="data" type="application/json">(.*?)</script>', page, re.S).group(1))
assert [r["ghost"] for r in d["robots"]] == [False, True], d["robots"]
assert "parts" in d["robots"][0]  # the world robot's own meshes
assert d["events"] and all(d["times"][0] <= e["t"] <= d["times"][-1] for e in d["events"]), d["events"]
assert any(o["name"] == "cup" for o in d["objects"]), [o["name"] for o in d["objects"]]
assert len(page) <= 5e6, len(page)
PY
  then echo "ok: shelly run --html -> $rc, page checked"; else fail "run's page: $out"; fi
elif grep -q "replay: not written (the run recorded no motion)" <<<"$out"; then
  echo "ok: shelly run --html -> $rc (no motion recorded)"
else
  fail "shelly run --html -> rc $rc, no replay line:"; echo "$out"
fi
check 3 "--html: cannot write '$tmp/none/r.html'" run "$TASK" --out "" --html "$tmp/none/r.html"

# Bad input: exit 3 naming file:line:column.
sed 's/rightElbow/rightElbo/' "$tmp/ok.csv" >"$tmp/unknown.csv"
# shelly plan --html: the planned path's replay, and its trajectory CSV read back by view.
check 0 "replay: $tmp/plan.html \([0-9]+ kB, [0-9]+ frames\)" plan --problem cup3_side --html "$tmp/plan.html" \
  --csv "$tmp/plan_path.csv" --trajectory "$tmp/plan_trajectory.csv" --png "$tmp/plan.png"
[ -s "$tmp/plan.html" ] || fail "plan --html wrote no page"
if grep -qE '<(script|link|img)[^>]* (src|href)=' "$tmp/plan.html"; then fail "plan's page loads a file"; fi
# An OctoMap scene: the world's cells are drawn (the checker's own octree, passed directly).
check 0 "replay: $tmp/clutter.html \([0-9]+ kB, [0-9]+ frames\), [0-9]+ OctoMap cells" plan --problem clutter_cup \
  --html "$tmp/clutter.html" --csv "" --trajectory "" --png ""
if python3 - "$tmp/clutter.html" <<'PY'
import json, re, sys
page = open(sys.argv[1]).read()
d = json.loads(re.search(r'<script id="data" type="application/json">(.*?)</script>', page, re.S).group(1))
maps = d["octomaps"]
assert len(maps) == 1 and maps[0]["source"] == "octree" and maps[0]["count"] > 1000, maps[0]["count"]
assert abs(maps[0]["resolution"] - 0.01) < 1e-12, maps[0]["resolution"]
PY
then echo "ok: plan's page holds the octree's cells"; else fail "plan's page has no octree cells"; fi
# view plays plan's trajectory CSV (t, q, q_vel, q_acc columns)
check 0 "wrote $tmp/from_plan.html: [0-9.]+ MB, [0-9]+ frames at 30 Hz" view --trajectory "$tmp/plan_trajectory.csv" --out "$tmp/from_plan.html"
{ echo "t,$joints,rightElbow_vel"; echo "0,-1.2,-0.2,0,1.0,0,0.3,0,nan"; } >"$tmp/vel_nan.csv"
check 3 "vel_nan.csv:2:9: 'rightElbow_vel' is not a finite number: 'nan'" view --trajectory "$tmp/vel_nan.csv" --out "$tmp/c.html"
{ echo "t,rightElbow_vel,$joints"; echo "0,0,-1.2,-0.2,0,1.0,0,0.3,0"; } >"$tmp/vel_first.csv"
check 3 "vel_first.csv:1:2: unknown joint 'rightElbow_vel'" view --trajectory "$tmp/vel_first.csv" --out "$tmp/c.html"
check 3 "--html: cannot write '$tmp/none/p.html'" plan --problem cup3_side --html "$tmp/none/p.html" --csv "" --trajectory "" --png ""
check 3 "unknown.csv:1:5: unknown joint 'rightElbo'" view --trajectory "$tmp/unknown.csv" --out "$tmp/c.html"
cut -d, -f1-4 "$tmp/ok.csv" >"$tmp/missing.csv"
check 3 "missing.csv:1:1: missing joint 'rightElbow'" view --trajectory "$tmp/missing.csv" --out "$tmp/c.html"
{ cat "$tmp/ok.csv"; echo "3,0,0"; } >"$tmp/columns.csv"
check 3 "columns.csv:4:4: 3 columns, the header has 8" view --trajectory "$tmp/columns.csv" --out "$tmp/c.html"
sed '3s/0.2,/nan,/' "$tmp/ok.csv" >"$tmp/nan.csv"
check 3 "nan.csv:3:[0-9]+: 'right[A-Za-z0-9]+' is not a finite number: 'nan'" view --trajectory "$tmp/nan.csv" --out "$tmp/c.html"
sed '3s/^2,/0,/' "$tmp/ok.csv" >"$tmp/time.csv"
check 3 "time.csv:3:1: t = 0 s is not after the previous sample's 0 s" view --trajectory "$tmp/time.csv" --out "$tmp/c.html"
check 3 "trajectory file '$tmp/none.csv' does not exist" view --trajectory "$tmp/none.csv" --out "$tmp/c.html"
# A binary file: refused on its first control byte, which is never echoed (an ESC would reach the terminal).
printf 't,\033[31m\n' >"$tmp/escape.csv"
check 3 "escape.csv:1: contains the control byte 0x1B at byte 3 of the line" view --trajectory "$tmp/escape.csv" --out "$tmp/c.html"
check 3 "map file '$tmp/none.bt' does not exist" view --map "$tmp/none.bt" --out "$tmp/c.html"
mkdir "$tmp/mapdir.bt"
check 3 "map file '$tmp/mapdir.bt' is a folder, not a file" view --map "$tmp/mapdir.bt" --out "$tmp/c.html"
check 3 "trajectory file '$tmp/mapdir.bt' is a folder, not a file" view --trajectory "$tmp/mapdir.bt" --out "$tmp/c.html"
echo "not a map" >"$tmp/garbage.bt"
check 3 "map file '$tmp/garbage.bt' is not a binary OctoMap" view --map "$tmp/garbage.bt" --out "$tmp/c.html"
if "$SHELLY" view --map "$tmp/garbage.bt" --out "$tmp/c.html" 2>&1 | grep -q "ERROR: "; then
  fail "OctoMap's own message reached the terminal"
fi
check 3 "unknown frame link 'nope'" view --frames base_link,nope --out "$tmp/c.html"
check 3 "$tmp/none.urdf" view --urdf "$tmp/none.urdf" --out "$tmp/c.html"
check 3 "--out" view --out "$tmp/no/such/dir/c.html"
[ -e "$tmp/c.html" ] && fail "a page was written despite bad input"
# Flags: exit 2 naming the flag.
check 2 "--out: the page's name must end in .html" view --out "$tmp/c.txt"
check 2 "--rate" view --rate 0 --out "$tmp/c.html"
check 2 "--event: expected SECONDS:NAME" view --event grasp --out "$tmp/c.html"
check 2 "--box size" view --box b 0 1 1 0 0 0 --out "$tmp/c.html"

if [ "$fails" -ne 0 ]; then echo "$fails check(s) failed"; exit 1; fi
echo "all view checks passed"
