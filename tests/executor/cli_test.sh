#!/usr/bin/env bash
# Checks the `shelly` command line: exit codes (0 ok, 1 expected failure, 2 usage, 3 bad
# input data, 4 internal error; never a signal), that messages name the flag, file:line or
# field at fault, that --json output parses as JSON, and that library noise stays out.
# Usage: cli_test.sh PATH/TO/shelly [SECTION]: SECTION is ik, robot, perception, bench or run
# (ctest runs them as five tests); without it, all.
set -u
SHELLY="$1"
SECTION="${2:-all}"
want() { [ "$SECTION" = all ] || [ "$SECTION" = "$1" ]; }
fails=0
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
fail() { echo "FAIL: $*"; fails=$((fails + 1)); }
# Output that must never reach a user: urdfdom's/OpenCV's logs, OctoMap's " done.", ANSI colour.
noise_re=$'\\[ERROR\\]|\\[ WARN|\\[ INFO|nodes to output stream|(^| )done\\.$|\033\\[|libpng'

# expect CODE PATTERN -- ARGS...: exit code CODE, output (stdout + stderr) matching PATTERN
# (grep -E), and no library noise.
expect() {
  local code="$1" pattern="$2"; shift 3
  local out rc
  out=$("$SHELLY" "$@" 2>&1); rc=$?
  if [ "$rc" != "$code" ] || ! grep -qE -- "$pattern" <<<"$out"; then
    fail "shelly $* -> rc $rc (want $code and /$pattern/), output:"; echo "$out"
  elif grep -qE -- "$noise_re" <<<"$out"; then
    fail "shelly $* -> library noise in the output:"; echo "$out"
  else
    echo "ok: shelly $* -> $rc"
  fi
}
# expect_json CODE PYTHON_ASSERTION -- ARGS...: exit CODE, stdout parses as one JSON value `j`
# and the assertion holds.
expect_json() {
  local code="$1" check="$2"; shift 3
  local out rc
  out=$("$SHELLY" "$@" 2>"$tmp/stderr"); rc=$?
  if [ "$rc" != "$code" ]; then
    fail "shelly $* -> rc $rc (want $code):"; echo "$out"; cat "$tmp/stderr"; return
  fi
  if ! python3 -c "import json,sys; j=json.load(sys.stdin); assert $check, j" <<<"$out"; then
    fail "shelly $* -> invalid JSON or ($check) false:"; echo "$out"; return
  fi
  echo "ok: shelly $* -> $rc, JSON: $check"
}

if want ik; then
# --- general ---
expect 0 "usage: shelly" -- help
expect 0 "exit codes: 0 ok" -- --help
expect 2 "usage: shelly" --
expect 2 "unknown command 'frobnicate'" -- frobnicate
expect 2 "unknown benchmark 'frobnicate'" -- bench frobnicate
expect 2 "bench" -- bench
expect 0 "perception" -- bench --help
for c in ik fk check acm tag simulate map "bench ik" "bench collision" "bench perception" "bench grasp" plan "bench planning"; do
  # shellcheck disable=SC2086
  expect 0 "--json|--urdf|--frames" -- $c --help
done
expect 0 "ALIGNAXIS" -- ik --help
expect 0 "tip position, m" -- ik --help
expect 0 "ms, in" -- bench ik --help
# --- plan (planning/: the committed problem set) ---
expect 2 "unknown planner 'RRTx'" -- plan --planner RRTx --problem cup1_side
expect 2 "either --problem NAME or a goal" -- plan
expect 3 "no problem 'nope'" -- plan --problem nope --png "$tmp/p.png"
expect 1 "no_valid_goal" -- plan --xyz 2 -0.2 0.9 --rpy 0 0 0 --csv "" --trajectory "" --png ""
expect_json 0 "j['status'] == 'solved' and j['goal_samples_valid'] >= 1 and len(j['path']) >= 2 and j['duration_s'] > 0" -- \
  plan --problem cup3_side --json --csv "$tmp/p.csv" --trajectory "$tmp/t.csv" --png "$tmp/p.png"
# A new user's trial: a goal outside the limits is bad input like a start (3, naming the joint);
# flags the problem file overrides are refused; two outputs on one path are refused.
expect 3 "--goal-config\[3\] \(rightElbow\) = 9 rad is outside its limits" -- plan --goal-config 0,0,0,9,0,0,0 --csv "" --trajectory "" --png ""
expect 3 "--start\[3\] \(rightElbow\) = 9 rad is outside its limits" -- plan --start 0,0,0,9,0,0,0 --goal-config home --csv "" --trajectory "" --png ""
expect 2 "--start cannot be used with --problem NAME" -- plan --problem cup3_side --start home
expect 2 "--rpy cannot be used with --problem NAME" -- plan --problem cup3_side --rpy 0 0 0
expect 2 "--yaw-axis cannot be used with --problem NAME" -- plan --problem cup3_side --yaw-axis 0.3 -0.2
expect 2 "--rpy needs --xyz" -- plan --goal-config home --rpy 0 0 0
expect 2 "--csv and --trajectory name the same file '$tmp/same.csv'" -- plan --problem cup3_side --csv "$tmp/same.csv" --trajectory "$tmp/same.csv"
expect 2 "--trajectory and --html name the same file" -- plan --problem cup3_side --csv "" --trajectory "$tmp/x.html" --html "$tmp/./x.html"
expect 2 "--planners: 'RRTConnect' is named twice" -- bench planning --planners RRTConnect,RRTConnect --runs 1

# --- ik ---
expect 0 "converged" -- ik --xyz 0.30 -0.25 0.80 --rpy 0 1.5708 0
expect_json 0 'j["status"] == "converged" and len(j["joints"]) == 7' -- ik --xyz 0.30 -0.25 0.80 --json
expect 0 "converged" -- ik --align 0 0 1 --to 1 0 0
expect 0 "converged" -- ik --advance 0 0 1 --distance 0.02
# 3 m away is out of reach: a failure status (which one is the solver's), exit 1.
expect 1 "POSE6D: (budget_exhausted|local_minimum|unreachable)" -- ik --xyz 3 0 0 --timeout 0.01
expect_json 1 'j["status"] in ("budget_exhausted", "local_minimum", "unreachable") and j["translation_error_m"] > 1' -- ik --xyz 3 0 0 --timeout 0.01 --json
expect 2 "--xyz\[1\]: 'abc' is not a number" -- ik --xyz 0.3 abc 0.8
expect 2 "--xyz" -- ik --xyz 0.3
expect 2 "exactly one target" -- ik
expect 2 "--bogus" -- ik --xyz 0.3 -0.2 0.8 --bogus
expect 2 "not one of right_arm" -- ik --chain tail --xyz 0.3 -0.2 0.8
expect 3 "unknown link 'nolink'" -- ik --root base_link --tip nolink --xyz 0.3 -0.2 0.8
expect 3 "cannot open URDF file '/nonexistent.urdf'" -- ik --urdf /nonexistent.urdf --xyz 0.3 -0.2 0.8
expect 3 "--seed-config\[3\] \(rightElbow\) = -1 rad is outside its limits \[0.01, 2.6\] rad" -- ik --xyz 0.3 -0.2 0.8 --seed-config 0,0,0,-1,0,0,0
expect 2 "--to: the direction is zero" -- ik --align 0 0 1 --to 0 0 0
expect 2 "--weights\[0\]: 2 is outside \[0, 1\]" -- ik --xyz 0.3 -0.2 0.8 --weights 2 1 1 0 0 0
# Hostile input (issue 7): each once said "converged", exit 0, or was silently accepted.
expect 2 "--xyz\[0\]: 1e308 is outside \[-1000, 1000\]" -- ik --xyz 1e308 0 0.8
expect 2 "--xyz\[0\]: 'inf' is not a finite number" -- ik --xyz inf 0 0.8 --json
expect 2 "--xyz\[2\]: 'nan' is not a finite number" -- ik --xyz 0 0 nan
expect 2 "--distance: 1e308 is outside \[-1000, 1000\] m" -- ik --advance 1 0 0 --distance 1e308
expect 2 "--advance\[0\]: 1e308 is outside \[-1000, 1000\]" -- ik --advance 1e308 1e308 0 --distance 0.05
expect 2 "--advance: the direction is zero" -- ik --advance 0 0 0 --distance 0.05
expect 2 "--random-seed: 99999999999999999999 is outside \[0, 18446744073709551615\]" -- ik --xyz 0.3 -0.2 0.8 --random-seed 99999999999999999999
expect 2 "--random-seed: '-1' is not a non-negative integer" -- ik --xyz 0.3 -0.2 0.8 --random-seed -1
expect 2 "--timeout: -1 s is not a duration in \(0, 3600\] s" -- ik --xyz 0.3 -0.2 0.8 --timeout -1
expect 2 "--timeout: 0 s is not a duration" -- ik --xyz 0.3 -0.2 0.8 --timeout 0
expect 2 "--solutions: 4294967296 is outside \[1, 1000\]" -- ik --xyz 0.3 -0.2 0.8 --solutions 4294967296
expect 2 "--solutions: '010x' is not an integer" -- ik --xyz 0.3 -0.2 0.8 --solutions 010x
expect 2 "--seed-config has 3 values; the chain base_link -> grabPositionHandR has 7 joints" -- ik --xyz 0.3 -0.2 0.8 --seed-config 0,0,0
expect 2 "--rpy needs --xyz" -- ik --align 0 0 1 --to 1 0 0 --rpy 0 0 0
fi

if want robot; then
# --- fk ---
expect 0 "grabPositionHandR in base_link" -- fk
expect_json 0 'j["tip_link"] == "grabPositionHandR" and len(j["tip_xyz_m"]) == 3' -- fk --json
expect 3 "--config\[3\] \(rightElbow\) = -1 rad is outside its limits" -- fk --config 0,0,0,-1,0,0,0
expect 0 "grabPositionHandR in base_link" -- fk --config 0,0,0,-1,0,0,0 --allow-outside-limits
expect 0 "rgbd_optical_frame in base_link" -- fk --chain head
expect 2 "--config\[1\]: 'x' is not a number" -- fk --config 0,x,0,0,0,0,0
expect 2 "--config\[6\]: '' is not a number" -- fk --config 0,0,0,1,0,0,
expect 0 "free: distance" -- check --chain head

# --- check, acm ---
expect 0 "free: distance" -- check
expect_json 0 'j["in_collision"] is False and j["distance_m"] > 0' -- check --json
# The hand in the chest screen (the elbow folded to 2.5 rad no longer collides since issue 10's
# arm meshes: 4.5 mm between the upper arm and the forearm).
expect 1 "in collision" -- check --config 0.47,-0.07,0.74,1.45,0.37,1.51,0.06
expect_json 1 'j["in_collision"] is True and len(j["pairs"]) > 0' -- check --config 0.47,-0.07,0.74,1.45,0.37,1.51,0.06 --json
expect 0 "free: distance 0.0045 m between rightShoulder2_link and rightElbow_link" -- check --config 0,-1.5,0,2.5,0,0,0
expect 3 "cannot open ACM file '/nonexistent.acm'" -- check --acm /nonexistent.acm
expect 2 "--padding: -1 is outside \[0, 1\] m" -- check --padding -1
expect 0 "allowed pairs" -- acm --samples 50 --margin 0.01 --out "$tmp/x.acm" --allow rightFinger1_link hand_tag_plate
expect 3 "unknown link 'nolink'" -- acm --samples 5 --out "$tmp/y.acm" --allow nolink base_link
expect 3 "--out: cannot write '/nonexistent/dir/z.acm'" -- acm --samples 5 --out /nonexistent/dir/z.acm
# A chain with nothing to check is free at an infinite (null) distance; an IK chain without
# joints is bad input, not an internal error; a folder is not an ACM.
expect 0 "free: distance inf m between \(none\) and \(none\)" -- check --root base_link --tip base_link
expect_json 0 'j["distance_m"] is None and j["in_collision"] is False' -- check --root rightElbow_link --tip rightElbow_link --json
expect 3 "has 0 joints" -- ik --root base_link --tip base_link --xyz 0 0 0
expect 3 "ACM file '.*' is not a regular file" -- check --acm "$tmp"
expect 2 "--allow base_link base_link: a link is not paired with itself" -- acm --samples 5 --out "$tmp/s.acm" --allow base_link base_link
# Without --out the matrix goes to stdout and the shipped file is untouched; the shipped
# file's hand-checked pairs survive a (small) regeneration.
shipped_acm="$(dirname "$0")/../../meshes/shelly/shelly.acm"
before=$(cksum <"$shipped_acm")
out=$("$SHELLY" acm --samples 30 2>/dev/null); rc=$?
if [ "$rc" = 0 ] && [ "$(cksum <"$shipped_acm")" = "$before" ] \
   && [ "$(grep -cE '^[^#]+ user( |$)' <<<"$out")" = 4 ] && grep -q "^# generator: samples 30 " <<<"$out"; then
  echo "ok: shelly acm --samples 30 -> stdout with the 4 user pairs, shipped file unchanged"
else
  fail "shelly acm --samples 30 -> rc $rc, user pairs $(grep -cE '^[^#]+ user( |$)' <<<"$out"), shipped changed? $before vs $(cksum <"$shipped_acm")"
fi

# --- library noise: urdfdom's coloured [ERROR] becomes our message ---
printf '<robot name="bad"><link name="a"/><joint name="j" type="revolute"><parent link="a"/></joint></robot>\n' >"$tmp/bad.urdf"
expect 3 "^shelly: URDF '.*bad.urdf' could not be parsed$" -- fk --urdf "$tmp/bad.urdf"
expect 3 "^  urdfdom: .*" -- fk --urdf "$tmp/bad.urdf"
printf 'not xml at all\n' >"$tmp/bad2.urdf"
expect 3 "bad2.urdf" -- fk --urdf "$tmp/bad2.urdf"
# urdfdom takes a joint origin of 1e300 m; the model refuses one beyond 1000 m, naming the
# file, the joint and the field.
printf '<robot name="huge"><link name="a"/><link name="b"/><joint name="j" type="fixed"><parent link="a"/><child link="b"/><origin xyz="0 1e300 0"/></joint></robot>\n' >"$tmp/huge.urdf"
expect 3 "huge.urdf: joint 'j': field 'origin' xyz is beyond 1000 m or not finite" -- fk --urdf "$tmp/huge.urdf"

# --- world (the simulated Shelly's perturbed world robot) ---
expect 0 "truncated at 2 sigma" -- world --help
expect 0 "18 transforms perturbed" -- world --sigma-t 0.05 --sigma-r 0.26 --seed 7 --out "$tmp/w1.urdf"
"$SHELLY" world --sigma-t 0.05 --sigma-r 0.26 --seed 7 --out "$tmp/w2.urdf" >/dev/null 2>&1
cmp -s "$tmp/w1.urdf" "$tmp/w2.urdf" || fail "world: the same seed gave different URDFs"
expect_json 0 'j["hand_offset_at_home_m"] == 0 and j["hand_offset_at_home_rad"] == 0' -- world --out "$tmp/w0.urdf" --json
expect_json 0 'j["hand_offset_at_home_m"] > 0.005 and j["truncation_sigmas"] == 2' -- world --sigma-t 0.05 --seed 7 --out "$tmp/w3.urdf" --json
# --redraw: seed 2 at the issue's sigma has the arm in the chest screen at home; redrawn once.
expect_json 0 'j["draws"] == 2 and j["refusals"] == ["rightShoulder2_link / chest_screen"] and j["seed_used"] != 2' -- world --sigma-t 0.05 --sigma-r 0.26 --seed 2 --redraw --out "$tmp/w4.urdf" --json
expect 0 "grabPositionHandR in base_link" -- fk --urdf "$tmp/w1.urdf"
# --sigma-at end-frames: the chains' scales in the JSON, the end frames' RMS the stated sigma;
# a pair the rotations' lever arms alone exceed (the issue's 50 mm / 0.26 rad) is bad input.
expect_json 0 'j["sigma_at"] == "end-frames" and j["end_frames"]["statistic"] == "rms" and [c["end_link"] for c in j["end_frames"]["chains"]] == ["grasp_frame", "rgbd_optical_frame"] and all(abs(c["rms_t_m"] - 0.05) < 1e-9 and abs(c["rms_r_rad"] - 0.1) < 1e-9 for c in j["end_frames"]["chains"])' -- world --sigma-t 0.05 --sigma-r 0.1 --sigma-at end-frames --seed 7 --out "$tmp/w5.urdf" --json
expect_json 0 'j["sigma_at"] == "transforms" and "end_frames" not in j' -- world --sigma-t 0.05 --seed 7 --out "$tmp/w6.urdf" --json
expect 3 "give sigma_t >= 0.12" -- world --sigma-t 0.05 --sigma-r 0.26 --sigma-at end-frames --out "$tmp/w7.urdf"
expect 2 "--sigma-at: 'tip' is neither" -- world --sigma-at tip
expect 2 "--sigma-t: -1 is outside \[0, 1\] m" -- world --sigma-t -1
expect 3 "--out: cannot write" -- world --out /nonexistent/dir/w.urdf
fi

if want perception; then
# --- simulate, map, tag ---
expect 2 "--frames: 4294967296 is outside \[1, 9999\]" -- simulate "$tmp/sim" --frames 4294967296
expect 2 "--frames: 0 is outside \[1, 9999\]" -- simulate "$tmp/sim" --frames 0
expect 2 "--seed: 18446744073709551615 \+ --frames - 1 overflows" -- simulate "$tmp/sim" --seed 18446744073709551615 --frames 2
expect 0 "sim_seed/0000.\{depth.png" -- simulate "$tmp/sim_seed" --seed 18446744073709551615 --frames 1
expect 0 "sim/0001.\{depth.png" -- simulate "$tmp/sim" --frames 3 --seed 1
expect 3 "folder '.*sim' is not empty \(12 frame files, 0 other entries\); give --force" -- simulate "$tmp/sim" --frames 2
expect 0 "sim/0001.\{depth.png" -- simulate "$tmp/sim" --frames 2 --seed 1 --force
[ ! -e "$tmp/sim/0002.depth.png" ] && [ ! -e "$tmp/sim/0002.joints" ] || fail "simulate --force left frame 0002 behind"
[ "$(ls "$tmp/sim" | wc -l)" = 8 ] || fail "simulate --force: want 8 files, got $(ls "$tmp/sim")"
mkdir -p "$tmp/sim_other" && touch "$tmp/sim_other/notes.txt"
expect 3 "not empty \(0 frame files, 1 other entries\)" -- simulate "$tmp/sim_other"
expect 3 "cannot create folder '/proc/shelly_sim'" -- simulate /proc/shelly_sim
# A failed write is an error, not a success (file size limit of 1 KiB: the PNG cannot be written).
out=$(ulimit -f 1; "$SHELLY" simulate "$tmp/sim_small" 2>&1); rc=$?
if [ "$rc" != 3 ] || ! grep -q "cannot write" <<<"$out"; then
  fail "simulate with a failing write -> rc $rc (want 3, 'cannot write'):"; echo "$out"
else
  echo "ok: simulate with a failing write -> 3"
fi

expect 0 "cup: centre" -- map "$tmp/sim"
[ -s "$tmp/sim/map.bt" ] || fail "map.bt missing"
expect_json 0 'j["cup_found"] and len(j["frames"]) == 2 and j["map"]["occupied_cells"] > 0' -- map "$tmp/sim" --out "$tmp/m2.bt" --json
# The tabletop of all frames fused (one scene): objects with boxes, the mug, its handle or why not.
expect_json 0 'len(j["objects"]) >= 1 and j["objects"][j["cup"]["object"]]["cup"] and 0.03 < j["cup"]["radius_m"] < 0.05 and j["handle"]["status"] in ("found", "not seen") and abs(j["table"]["height_m"] - 0.75) < 0.005' -- map "$tmp/sim" --out "$tmp/m4.bt" --json
expect 0 "^object 0: box .* m tall" -- map "$tmp/sim" --out "$tmp/m4.bt"
# A wall 1 m in front of the camera (every pixel 1000 mm) is no table: exit 1, and why.
mkdir "$tmp/wall"; cp "$tmp/sim/0000.joints" "$tmp/wall/"
python3 -c 'import struct, sys, zlib
row = b"\0" + struct.pack(">H", 1000) * 640
chunk = lambda t, d: struct.pack(">I", len(d)) + t + d + struct.pack(">I", zlib.crc32(t + d))
open(sys.argv[1], "wb").write(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", 640, 480, 16, 0, 0, 0, 0)) + chunk(b"IDAT", zlib.compress(row * 480)) + chunk(b"IEND", b""))' "$tmp/wall/0000.depth.png"
expect 1 "^table: not found: .* is refused: its normal is [0-9.]+ deg from \+z \(at most 10.0\)" -- map "$tmp/wall"
expect 1 "^cup: not found: no table" -- map "$tmp/wall"
expect_json 1 'not j["table_found"] and not j["cup_found"] and j["cup_reason"] == "no table" and "refused_plane" in j' -- map "$tmp/wall" --json
expect 0 "tag36h11 id 25" -- tag "$tmp/sim/0000.color.png"
# The map never overwrites the frames it reads; a comment may follow a joint's value.
cp "$tmp/sim/0000.joints" "$tmp/joints.bak"
expect 3 "--out: '.*sim/0000.joints' is a frame file of" -- map "$tmp/sim" --out "$tmp/sim/0000.joints"
expect 3 "--out: '.*0000.depth.png' is a frame file of" -- map "$tmp/sim" --out "$tmp/sim/../sim/0000.depth.png"
cmp -s "$tmp/sim/0000.joints" "$tmp/joints.bak" || fail "map --out overwrote a frame"
sed -i '1s/$/   # a comment after the value/' "$tmp/sim/0000.joints"
expect 0 "cup: centre" -- map "$tmp/sim" --out "$tmp/m3.bt"
cp "$tmp/joints.bak" "$tmp/sim/0000.joints"
# Intrinsics flags are range-checked and named; a tag pose is never printed as NaN.
expect 2 "--cx: 1e308 is outside \[0, 10000\] px" -- tag "$tmp/sim/0000.color.png" --cx 1e308
expect 2 "--fx: 0 is outside \[1, 100000\] px" -- tag "$tmp/sim/0000.color.png" --fx 0
expect 2 "--p1: 1e308 is outside \[-1, 1\]" -- tag "$tmp/sim/0000.color.png" --p1 1e308
expect 2 "--fx: 1e-300 is outside" -- map "$tmp/sim" --fx 1e-300
expect 2 "--xyz\[0\]: '0x10' is not a number" -- ik --xyz 0x10 -0.25 0.8
expect 3 "colour image '.*' is not a regular file" -- tag "$tmp/sim"
# A PNG of 0 pixels a side: libpng's "Image width is zero in IHDR" reached the terminal
# (session 15); now our error alone, naming the file (a 1x1 image is read: no tag in it).
png0() {  # png0 FILE W H DEPTH: a grey PNG of W x H pixels
  python3 -c 'import struct, sys, zlib
w, h, d = int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])
chunk = lambda t, b: struct.pack(">I", len(b)) + t + b + struct.pack(">I", zlib.crc32(t + b))
raw = (b"\0" + b"\0" * (w * d // 8)) * h
open(sys.argv[1], "wb").write(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, d, 0, 0, 0, 0)) + chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b""))' "$@"
}
png0 "$tmp/zero.png" 0 0 8
expect 3 "colour image '.*zero.png' is 0x0 pixels; a side must be at least 1" -- tag "$tmp/zero.png"
png0 "$tmp/one.png" 1 1 8
expect 1 "no tag found in .*one.png" -- tag "$tmp/one.png"
mkdir "$tmp/zdepth"; cp "$tmp/sim/0000.joints" "$tmp/sim/0000.color.png" "$tmp/zdepth/"
png0 "$tmp/zdepth/0000.depth.png" 0 0 16
expect 3 "depth image '.*zdepth/0000.depth.png' is 0x0 pixels" -- map "$tmp/zdepth" --out "$tmp/z.bt"
png0 "$tmp/zdepth/0000.depth.png" 1 1 16
expect 3 "image '.*zdepth/0000.depth.png' is 1x1, the intrinsics say 640x480" -- map "$tmp/zdepth" --out "$tmp/z.bt"
png0 "$tmp/zdepth/0000.depth.png" 640 480 8
expect 3 "depth image '.*zdepth/0000.depth.png' is not a 16-bit single-channel PNG" -- map "$tmp/zdepth" --out "$tmp/z.bt"
expect_json 0 'j["tags"][0]["id"] == 25' -- tag "$tmp/sim/0000.color.png" --json
expect 0 "corner reprojection error: [0-9.]+ px RMS, [0-9.]+ px max" -- tag "$tmp/sim/0000.color.png"
expect_json 0 'j["tags"][0]["reprojection_error_max_px"] < 1' -- tag "$tmp/sim/0000.color.png" --json
expect 2 "--family: 'tag99h1' is not one of tag16h5, .*tagStandard52h13" -- tag "$tmp/sim/0000.color.png" --family tag99h1
expect 3 "image ./nonexistent.png. cannot be opened" -- tag /nonexistent.png
expect 2 "IMAGE" -- tag
expect 3 "no NNNN.depth.png frames" -- map "$tmp"
expect 3 "frames directory '/nonexistent_frames' does not exist" -- map /nonexistent_frames
expect 2 "--fx: -5 is outside \[1, 100000\] px" -- map "$tmp/sim" --fx -5
# map checks --out before any work (no frame line is printed).
expect 3 "^shelly: --out: cannot write '/nonexistent/dir/m.bt': folder '/nonexistent/dir' does not exist$" -- map "$tmp/sim" --out /nonexistent/dir/m.bt
expect 3 "^shelly: --out: '.*' is a folder$" -- map "$tmp/sim" --out "$tmp"

# .joints files: one bad frame each, in a copy of the good frames.
bad_frame() {  # bad_frame NAME CONTENT: a frames folder whose 0000.joints is CONTENT
  rm -rf "$tmp/$1"; mkdir "$tmp/$1"; cp "$tmp/sim/0000.depth.png" "$tmp/$1/"
  printf "$2" >"$tmp/$1/0000.joints"
}
joints=$(cat "$tmp/sim/0000.joints")
bad_frame empty ''
expect 3 "empty/0000.joints: no value for .*head_pitch_joint" -- map "$tmp/empty"
bad_frame limit "$(sed 's/^head_pitch_joint .*/head_pitch_joint 50/' <<<"$joints")\n"
line=$(grep -n '^head_pitch_joint' "$tmp/limit/0000.joints" | cut -d: -f1)
expect 3 "limit/0000.joints:$line: head_pitch_joint = 50 rad is outside its limits \[-1, 1\] rad" -- map "$tmp/limit"
bad_frame unknown "$joints\nbogus_joint 0.1\n"
expect 3 "unknown/0000.joints:$(( $(wc -l <<<"$joints") + 1 )): 'bogus_joint' is not a movable joint" -- map "$tmp/unknown"
bad_frame nan "$(sed 's/^head_yaw_joint .*/head_yaw_joint abc/' <<<"$joints")\n"
expect 3 "nan/0000.joints:[0-9]+: value 'abc' of 'head_yaw_joint' is not a finite number" -- map "$tmp/nan"
bad_frame extra "$(sed 's/^head_yaw_joint .*/head_yaw_joint 0.1 0.2/' <<<"$joints")\n"
expect 3 "extra/0000.joints:[0-9]+: unexpected field '0.2'" -- map "$tmp/extra"
bad_frame twice "$joints\nhead_yaw_joint 0.1\n"
expect 3 "twice/0000.joints:[0-9]+: joint 'head_yaw_joint' already given on line" -- map "$tmp/twice"
bad_frame novalue "head_yaw_joint\n"
expect 3 "novalue/0000.joints:1: joint 'head_yaw_joint' has no value" -- map "$tmp/novalue"

# Sequences of one scene with camera poses: the TUM RGB-D layout and NNNN.pose (no self-filter).
expect 0 "tum/\{rgb.txt,depth.txt,groundtruth.txt,truth.txt\}" -- simulate "$tmp/tum" --layout tum --frames 3
cup=$(sed -n 's/^cup_center_m //p' "$tmp/tum/truth.txt" | tr -d ' ')  # the simulated cup, base_link
near_cup="sum((a - b) ** 2 for a, b in zip(j['cup']['center_W_m'], [$cup])) ** 0.5 < 0.005"
expect_json 0 'j["layout"] == "tum" and j["association"]["matched"] == 3 and not j["self_filter"] and j["map"]["occupied_cells"] > 1000 and j["color_map"].endswith("map.ot") and '"$near_cup" -- map "$tmp/tum" --color --json
[ -s "$tmp/tum/map.ot" ] || fail "map --color wrote no map.ot"
cp -r "$tmp/tum" "$tmp/tum_gap" && sed -i '4d' "$tmp/tum_gap/groundtruth.txt"
expect 0 "layout tum: 2 of 3 depth frames .*\(0 without rgb, 1 without a pose: not inserted\)" -- map "$tmp/tum_gap"
cp -r "$tmp/tum" "$tmp/tum_bad" && sed -i '4s/ [^ ]*$/ abc/' "$tmp/tum_bad/groundtruth.txt"
expect 3 "tum_bad/groundtruth.txt:4: field 'qw' = 'abc' is not a finite number" -- map "$tmp/tum_bad"
rm "$tmp/tum_gap/$(sed -n 3p "$tmp/tum_gap/rgb.txt" | cut -d' ' -f2)"
expect 3 "tum_gap/rgb.txt:3: field 'filename': '.*' does not exist" -- map "$tmp/tum_gap"
expect 2 "--max-dt: -1 is outside" -- map "$tmp/tum" --max-dt -1
expect 0 "tum/\{rgb.txt,depth.txt" -- simulate "$tmp/tum" --layout tum --frames 2 --force
[ "$(ls "$tmp/tum/rgb" | wc -l)" = 2 ] || fail "simulate --layout tum --force left old images: $(ls "$tmp/tum/rgb")"
expect 0 "0001.\{depth.png,color.png,pose,truth\}" -- simulate "$tmp/posed" --layout pose --frames 2
expect 0 "self-filter off \(no joint states" -- map "$tmp/posed"
cup=$(sed -n 's/^cup_center_m //p' "$tmp/posed/0000.truth" | tr -d ' ')
near_cup="sum((a - b) ** 2 for a, b in zip(j['cup']['center_W_m'], [$cup])) ** 0.5 < 0.005"
expect_json 0 'j["pose_source"] == "pose" and '"$near_cup" -- map "$tmp/posed" --out "$tmp/posed.bt" --json
cp "$tmp/sim/0000.joints" "$tmp/posed/0001.joints"
expect 3 "frame '.*posed/0001' has both a .joints and a .pose file" -- map "$tmp/posed"
rm "$tmp/posed/0001.joints" "$tmp/posed/0001.depth.png"
expect 3 "frame '.*posed/0001' has a .pose file but no depth image" -- map "$tmp/posed"
fi

if want bench; then
# --- benchmarks (small; their goals depend on speed, so only the report's shape is checked) ---
expect 2 "--samples: 4294967297 is outside \[1, 10000000\]" -- bench ik --samples 4294967297
expect 2 "--samples: 0 is outside" -- bench ik --samples 0
expect 2 "--budget-ms: 0 is outside \[0.001, 10000\] ms" -- bench ik --budget-ms 0
expect 3 "--plot: cannot write '/nonexistent/dir/x.png'" -- bench ik --samples 2 --plot /nonexistent/dir/x.png
expect 2 "--plot: 'x.txt' does not end in .png" -- bench ik --samples 2 --plot x.txt
expect 3 "--plot: cannot create '/proc/x.png'" -- bench perception --frames 1 --plot /proc/x.png
expect 2 "--plot: '/dev/full' does not end in .png" -- bench ik --samples 2 --plot /dev/full
out=$("$SHELLY" bench ik --samples 20 --json --plot "$tmp/ik.png" 2>&1); rc=$?
if [ ! -s "$tmp/ik.png" ] || [ "$(head -c 4 "$tmp/ik.png" | tail -c 3)" != "PNG" ]; then
  fail "bench ik did not write a PNG"
fi
if [ "$rc" -gt 1 ] || ! python3 -c '
import json, sys
j = json.load(sys.stdin)
# Success within the 5 ms budget depends on the machine'"'"'s load: only the shape is checked.
assert j["kdl_nr_jl"]["samples"] == 20 and 0 <= j["shelly"]["success_rate"] <= 1, j
assert "random_seed" in j["shelly"] and "mid_limits_seed_iterations" in j["shelly"], j
assert j["shelly"]["status_mismatches"] == 0 and j["unreachable"]["iterations"] == 0, j
assert len(j["goals"]) == 16, j
assert all(set(g) == {"name", "met", "measured", "comparison", "threshold"} for g in j["goals"])
assert j["goals_met"] == all(g["met"] for g in j["goals"])
assert (j["goals_met"] and '"$rc"' == 0) or (not j["goals_met"] and '"$rc"' == 1)
' <<<"$out"; then
  fail "shelly bench ik --samples 20 --json -> rc $rc:"; echo "$out"
else
  echo "ok: shelly bench ik --samples 20 --json -> $rc"
fi
out=$("$SHELLY" bench ik --samples 10 --plot "$tmp/ik3.png" 2>&1); rc=$?
last=$(tail -n 2 <<<"$out" | head -n 1)
if grep -qE "^goal shelly_success_rate >= 0\.999: (met|MISSED) \([0-9.e+-]+\)$" <<<"$out" \
   && { { [ "$rc" = 0 ] && [ "$last" = "all 16 goals met" ]; } \
        || { [ "$rc" = 1 ] && grep -q "^goals MISSED: " <<<"$last"; }; }; then
  echo "ok: bench ik text report ends with the goals (rc $rc: $last)"
else
  fail "bench ik text report -> rc $rc, last lines:"; echo "$out" | tail -n 4
fi
out=$("$SHELLY" bench collision --samples 50 --json 2>&1); rc=$?
if [ "$rc" -gt 1 ] || ! python3 -c '
import json, sys
j = json.load(sys.stdin)
assert j["mismatches"] == 0 and j["samples"] == 50 and j["scene_us"] > 0, j
assert [g["name"] for g in j["goals"]][0] == "scene_median_us", j
assert j["free_scene_us"] > 0 and j["free_octomap_us"] > 0 and j["precheck_mismatches"] == 0, j
' <<<"$out"; then
  fail "shelly bench collision --samples 50 --json -> rc $rc:"; echo "$out"
else
  echo "ok: shelly bench collision --json -> $rc"
fi
out=$("$SHELLY" bench perception --frames 1 --plot "$tmp/p.png" 2>&1); rc=$?
[ -s "$tmp/p.png" ] || fail "bench perception wrote no PNG"
if [ "$rc" -gt 1 ] || ! grep -qE "^goal self_filter_plus_insert_ms <= 30: (met|MISSED) \([0-9.]+\)$" <<<"$out" \
   || ! grep -qE "^(all 13 goals met|goals MISSED: .*)$" <<<"$out" || grep -qE -- "$noise_re" <<<"$out" \
   || ! grep -qE "belief is off by up to 0\.030 rad a joint and the camera by 0\.010 m / 0\.0087 rad" <<<"$out"; then
  fail "shelly bench perception --frames 1 -> rc $rc:"; echo "$out"
else
  echo "ok: shelly bench perception -> $rc"
fi
out=$("$SHELLY" bench perception --frames 1 --json --plot "$tmp/p2.png" 2>&1); rc=$?
if [ "$rc" -gt 1 ] || ! python3 -c '
import json, sys
j = json.load(sys.stdin)
for k in ("insert_ms", "self_filter_ms", "leak_rate", "cup_error_mm", "tag_error_mm", "tag_error_rad",
          "render_ms", "handle_error_deg", "tag_detect_ms", "apriltag_only_ms"):
    assert k in j, k
assert j["tags_in_view"] >= 20 and j["tag_timing_tags_found"] == 5, j
assert len(j["goals"]) == 13 and j["goals"][0]["name"] == "self_filter_plus_insert_ms" and j["goals"][8]["name"] == "render_ms" and j["goals"][9]["name"] == "handle_error_max_deg" and j["goals"][12]["name"] == "tag_timing_tags_found", j
assert j["perturbation"] == {"joint_rad": 0.03, "camera_offset_m": 0.01, "camera_offset_rad": 0.0087266}, j
' <<<"$out"; then
  fail "shelly bench perception --frames 1 --json -> rc $rc:"; echo "$out"
else
  echo "ok: shelly bench perception --json -> $rc"
fi
expect 2 "--frames: 4294967296 is outside" -- bench perception --frames 4294967296
# Out of memory is an internal error (exit 4) with a message, not a crash: 400 MB of address
# space runs fk but not 10^7 IK targets. Checked on plain builds (what CI runs). An ASan build
# cannot run under ulimit -v (its shadow memory needs terabytes of address space), and GCC 12's
# ASan aborts in operator new on exhaustion whatever allocator_may_return_null says, so there
# this one check cannot be made and says so.
if nm -D "$SHELLY" 2>/dev/null | grep -q " U __asan_init"; then
  echo "not checked under ASan: out of memory -> exit 4 (ulimit -v and ASan's operator new do not mix)"
else
out=$(ulimit -v 400000; "$SHELLY" fk 2>&1); rc=$?
[ "$rc" = 0 ] || fail "fk within 400 MB -> rc $rc: $out"
out=$(ulimit -v 400000; timeout 60 "$SHELLY" bench ik --samples 10000000 --plot "$tmp/oom.png" 2>&1); rc=$?
if [ "$rc" != 4 ] || [ "$out" != "shelly: out of memory" ]; then
  fail "bench ik --samples 10000000 within 400 MB -> rc $rc (want 4, 'shelly: out of memory'): $out"
else
  echo "ok: bench ik --samples 10000000 within 400 MB -> 4"
fi
fi
expect 3 "--plot: cannot write" -- bench perception --frames 1 --plot /nonexistent/p.png
# bench grasp: flags checked before any task; two tasks through the runner, the issue's fields.
expect 2 "--tasks: 0 is outside \[1, 100000\]" -- bench grasp --tasks 0
expect 2 "--task: 3 is outside \[0, 2\]" -- bench grasp --tasks 3 --task 3
expect 2 "--sigma-t: 0.3 is outside \[0, 0.2\] m" -- bench grasp --sigma-t 0.3
expect 2 "--sigma-r: -1 is outside \[0, 0.5\] rad" -- bench grasp --sigma-r -1
expect 2 "--world-urdf gives the world robot" -- bench grasp --world-urdf "$tmp/w.urdf" --sigma-t 0.01
expect 2 "--sigma-at: 'ends' is neither" -- bench grasp --sigma-at ends
expect 2 "--out writes one task's pictures: give --task I too" -- bench grasp --tasks 2 --out "$tmp"
expect 2 "--out: '$tmp/absent' is not a directory" -- bench grasp --tasks 2 --task 0 --out "$tmp/absent"
expect 3 "give sigma_t >= 0.12" -- bench grasp --sigma-t 0.05 --sigma-r 0.26 --sigma-at end-frames
expect 3 "nonexistent" -- bench grasp --world-urdf /nonexistent/world.urdf
out=$("$SHELLY" bench grasp --tasks 2 --seed 3 --json 2>&1); rc=$?
if [ "$rc" -gt 1 ] || ! python3 -c '
import json, sys
j = json.load(sys.stdin)
for k in ["tasks", "graspable", "refused", "success_rate", "collisions", "mean_servo_error_mm",
          "max_servo_error_mm", "mean_servo_error_rad", "mean_grasp_error_mm", "mean_corrections",
          "mean_compute_s", "mean_sim_s", "per_task", "goals", "goals_met"]:
    assert k in j, k
assert j["tasks"] == 2 and len(j["per_task"]) == 2, j
assert j["refused"] <= 2 - j["graspable"], j
assert [g["name"] for g in j["goals"]] == ["success_rate", "collisions", "mean_servo_error_mm",
    "mean_servo_error_rad", "mean_grasp_error_mm", "mean_compute_s"], j
for t in j["per_task"]:
    assert t["status"] in ("grasped", "not_graspable", "failed"), t
    assert t["audited_states"] > 0, t
    assert t["success"] == ((t["graspable"] and t["status"] == "grasped" and t["colliding_states"] == 0)
                            or (not t["graspable"] and t["refused"] and not t["wrong_refusal"])), t
    assert t["wrong_refusal"] == (t["refused"] and t["refusal_runner_feasible"] > 0), t
assert j["wrong_refusals"] == [t["index"] for t in j["per_task"] if t["wrong_refusal"]], j
assert sorted(i for o in j["outcomes"] for i in o["tasks"]) == [0, 1], j["outcomes"]
assert all(t["outcome"] in [o["outcome"] for o in j["outcomes"]] for t in j["per_task"]), j
assert (j["goals_met"] and '"$rc"' == 0) or (not j["goals_met"] and '"$rc"' == 1)
assert j["refusals_checked"] == j["refused"], j  # every refusal searched again on the truth
assert all((t["refusal_dense_feasible"] is not None) == t["refused"] for t in j["per_task"]), j
' <<<"$out"; then
  fail "shelly bench grasp --tasks 2 --json -> rc $rc:"; echo "$out"
else
  echo "ok: shelly bench grasp --tasks 2 --json -> $rc"
fi
fi

if want run; then
# --- a new user's hostile trial of run, bench grasp and study grasp: every one a clear error
# naming file:line:field or the flag, refused before any work (none of these runs a task) ---
task() {  # task NAME [SED-EXPRESSION]: the default task's lines, one of them changed
  printf '%s\n' "model default" "world perturb sigma_t 0.003 sigma_r 0.01 seed 1" "backlash default" \
    "seed 1" "table 0.50 -0.15 0.70 0.60 0.80" "mug cup 0.51 -0.37 0.70 2.88" "look" "grasp cup" \
    "lift 0.10" | sed -e "${2:-}" >"$tmp/$1.task"
}
expect 3 "/nonexistent/t.task:0: file: cannot be read" -- run /nonexistent/t.task
expect 3 "$tmp:0: file: is a folder, not a task file" -- run "$tmp"
: >"$tmp/empty.task"
expect 3 "empty.task:0: commands: the file is empty" -- run "$tmp/empty.task"
task truncated; head -c 140 "$tmp/truncated.task" >"$tmp/cut.task"  # ends inside the mug's line
expect 3 "cut.task:6: HANDLE_YAW: missing" -- run "$tmp/cut.task"
head -c 600 /bin/sh >"$tmp/binary.task"
expect 3 "binary.task:1: line: contains (a NUL byte|the control byte)" -- run "$tmp/binary.task"
printf 'look\n\033[31mhome\n' >"$tmp/escape.task"
expect 3 "escape.task:2: line: contains the control byte 0x1B at column 1" -- run "$tmp/escape.task"
for v in nan inf -inf 1e999 1e308; do
  task nan 's/^mug cup 0.51/mug cup '"$v"'/'
  expect 3 "nan.task:6: X: '$v' is (not a|outside)" -- run "$tmp/nan.task"
  task nan 's/2.88$/'"$v"'/'
  expect 3 "nan.task:6: HANDLE_YAW: '$v' is (not a|outside)" -- run "$tmp/nan.task"
  task nan 's/^table 0.50/table '"$v"'/'
  expect 3 "nan.task:5: CX: '$v' is (not a|outside)" -- run "$tmp/nan.task"
  task nan 's/sigma_t 0.003/sigma_t '"$v"'/'
  expect 3 "nan.task:2: sigma_t: '$v' is (not a|outside)" -- run "$tmp/nan.task"
  task nan 's/^lift 0.10/lift '"$v"'/'
  expect 3 "nan.task:9: M: '$v' is (not a|outside)" -- run "$tmp/nan.task"
done
task off 's/^mug cup 0.51 -0.37/mug cup 1.50 -0.37/'
expect 3 "off.task:6: X Y: mug 'cup': its base .* is not wholly on what is at its height: the table's top spans x 0.200..0.800" -- run "$tmp/off.task"
task float 's/^mug cup 0.51 -0.37 0.70/mug cup 0.51 -0.37 0.90/'
expect 3 "float.task:6: Z: mug 'cup': its bottom at 0.900 m stands on nothing" -- run "$tmp/float.task"
task sunk 's/^mug cup 0.51 -0.37 0.70/mug cup 0.51 -0.37 0.50/'
expect 3 "sunk.task:6: Z: mug 'cup': its bottom at 0.500 m stands on nothing" -- run "$tmp/sunk.task"
task robot 's/^mug cup 0.51 -0.37 0.70/mug cup 0.0 -0.15 0.80/'  # at the shoulder
expect 3 "robot.task:6: Z: mug 'cup'" -- run "$tmp/robot.task"
task wmissing 's#^world perturb.*#world urdf /nonexistent/w.urdf#'
expect 3 "wmissing.task:2: world urdf: .*/nonexistent/w.urdf" -- run "$tmp/wmissing.task"
printf '<robot name="x"><link\n' >"$tmp/bad.urdf"
task wbad 's#^world perturb.*#world urdf bad.urdf#'
expect 3 "wbad.task:2: world urdf: .*could not be parsed" -- run "$tmp/wbad.task"
printf '<robot name="x"><link name="base_link"/></robot>\n' >"$tmp/tiny.urdf"
task wtiny 's#^world perturb.*#world urdf tiny.urdf#'
expect 3 "wtiny.task:2: world urdf: '.*tiny.urdf' is not a robot the simulated Shelly can drive: motor joint 'rightShoulder1'" -- run "$tmp/wtiny.task"
# A world robot 1e300 m away ran to perception_failed (exit 1); now the file, joint and field.
printf '<robot name="huge"><link name="a"/><link name="b"/><joint name="j" type="fixed"><parent link="a"/><child link="b"/><origin xyz="1e300 0 0"/></joint></robot>\n' >"$tmp/whuge.urdf"
task whuge 's#^world perturb.*#world urdf whuge.urdf#'
expect 3 "whuge.task:2: world urdf: .*whuge.urdf: joint 'j': field 'origin' xyz is beyond 1000 m or not finite" -- run "$tmp/whuge.task"
# An end-frame sigma pair no end-frame error of this robot can have: bad input naming the line.
task wsigma 's#^world perturb.*#world perturb sigma_t 0.05 sigma_r 0.26 seed 1 sigma_at end-frames#'
expect 3 "wsigma.task:2: sigma_at: .*give sigma_t >= 0.12" -- run "$tmp/wsigma.task"
task mtiny 's#^model default#model tiny.urdf#'
expect 3 "mtiny.task:1: model: '.*tiny.urdf' is not a robot the simulated Shelly can drive" -- run "$tmp/mtiny.task"
# A model / world URDF whose collision mesh is missing, empty, truncated or not finite: refused
# before the run, naming the task's line, the link and the mesh.
shipped_dir="$(cd "$(dirname "$0")/../../meshes/shelly" && pwd)"
sed "s#filename=\"stl/#filename=\"$shipped_dir/stl/#g" "$shipped_dir/shelly.urdf" >"$tmp/abs.urdf"
: >"$tmp/empty.stl"
head -c 500 "$shipped_dir/stl/rightElbow_link.stl" >"$tmp/cut.stl"
printf 'solid x\nfacet normal 0 0 1\nouter loop\nvertex nan 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid x\n' >"$tmp/nan.stl"
printf 'solid x\nfacet normal 0 0 1\nouter loop\nvertex 1e38 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid x\n' >"$tmp/far.stl"
for m in nonexistent empty cut nan far; do
  sed "s#$shipped_dir/stl/rightElbow_link.stl#$tmp/$m.stl#" "$tmp/abs.urdf" >"$tmp/mesh_$m.urdf"
done
task mmesh 's#^model default#model mesh_nonexistent.urdf#'
expect 3 "mmesh.task:1: model: link 'rightElbow_link' of '.*mesh_nonexistent.urdf': mesh file '.*nonexistent.stl' cannot be opened" -- run "$tmp/mmesh.task"
task wmesh 's#^world perturb.*#world urdf mesh_empty.urdf#'
expect 3 "wmesh.task:2: world urdf: link 'rightElbow_link' of '.*mesh_empty.urdf': mesh file '.*empty.stl' could not be read" -- run "$tmp/wmesh.task"
task mcut 's#^model default#model mesh_cut.urdf#'
expect 3 "mcut.task:1: model: link 'rightElbow_link' of '.*mesh_cut.urdf': mesh file '.*cut.stl' could not be read" -- run "$tmp/mcut.task"
task mnan 's#^model default#model mesh_nan.urdf#'
expect 3 "mnan.task:1: model: link 'rightElbow_link' of '.*mesh_nan.urdf': mesh file '.*nan.stl': vertex 0 is not finite" -- run "$tmp/mnan.task"
# A vertex at 1e38 m was read (`shelly check` said free): beyond 1000 m, refused (session 14).
task wfar 's#^world perturb.*#world urdf mesh_far.urdf#'
expect 3 "wfar.task:2: world urdf: link 'rightElbow_link' of '.*mesh_far.urdf': mesh file '.*far.stl': vertex 0 is beyond 1000 m \(scaled\)" -- run "$tmp/wfar.task"
expect 3 "mesh file '.*far.stl': vertex 0 is beyond 1000 m \(scaled\)" -- check --config home --urdf "$tmp/mesh_far.urdf"
# A robot without the hand's tag frame: SimWorld's internal error (exit 4) after the run began
# (session 15); now refused first, naming the task's line or the flag and the link.
python3 -c 'import re, sys
s = open(sys.argv[1]).read()
s = re.sub(r"  <joint name=\"hand_tag_plate_to_hand_tag\".*?</joint>\n", "", s, flags=re.S)
s = re.sub(r"  <link name=\"hand_tag\"\s*/>\n|  <link name=\"hand_tag\">.*?</link>\n", "", s, flags=re.S)
open(sys.argv[2], "w").write(s)' "$tmp/abs.urdf" "$tmp/notag.urdf"
grep -q 'name="hand_tag"' "$tmp/notag.urdf" && fail "notag.urdf still has hand_tag"
cp "$shipped_dir/shelly.acm" "$tmp/notag.acm"
task wnotag 's#^world perturb.*#world urdf notag.urdf#'
expect 3 "wnotag.task:2: world urdf: '.*notag.urdf' is not a robot the simulated Shelly can drive: it has no link 'hand_tag'" -- run "$tmp/wnotag.task"
task good
expect 3 "^shelly: --urdf: '.*notag.urdf' is not a robot the simulated Shelly can drive: it has no link 'hand_tag'" -- run "$tmp/good.task" --out "" --urdf "$tmp/notag.urdf"
expect 3 "^shelly: --urdf: '.*notag.urdf' is not a robot the simulated Shelly can drive: it has no link 'hand_tag'" -- bench grasp --tasks 1 --urdf "$tmp/notag.urdf"
# A binary or hexadecimal problem file: refused on its line, no control byte echoed.
head -c 600 /bin/sh >"$tmp/binary_problems.txt"
expect 3 "binary_problems.txt:1: line: contains the control byte 0x7F at column 1" -- bench planning --problems "$tmp/binary_problems.txt" --runs 1 --no-peer --log ""
printf 'scene s\ntable 0x1p-1 0.5 -0.15\n' >"$tmp/hex_problems.txt"
expect 3 "hex_problems.txt:2: field 'height': '0x1p-1' is not a finite number" -- plan --problems "$tmp/hex_problems.txt" --problem p --csv "" --trajectory "" --png ""
task good
expect 3 "--out: cannot create the folder '/dev/null/x'" -- run "$tmp/good.task" --out /dev/null/x
expect 3 "--report: cannot write" -- run "$tmp/good.task" --out "" --report /dev/null/r.json
expect 3 "--html: cannot write" -- run "$tmp/good.task" --out "" --html /nonexistent/r.html
expect 2 "--time-limit" -- run "$tmp/good.task" --out "" --time-limit nan
expect 2 "--corrections: -1 is outside" -- run "$tmp/good.task" --out "" --corrections -1
expect 2 "--tasks: -1 is outside \[1, 100000\]" -- bench grasp --tasks -1
expect 2 "--tasks: '1e9' is not an integer" -- bench grasp --tasks 1e9
expect 2 "--tasks: 1000000000 is outside \[1, 100000\]" -- bench grasp --tasks 1000000000
expect 2 "--sigma-t: -1 is outside" -- bench grasp --sigma-t -1
expect 2 "--sigma-t: 'nan' is not a finite number" -- bench grasp --sigma-t nan
expect 2 "--sigma-r: 'inf' is not a finite number" -- bench grasp --sigma-r inf
expect 3 "--world-urdf: .*could not be parsed" -- bench grasp --world-urdf "$tmp/bad.urdf"
expect 3 "--world-urdf: '.*tiny.urdf' is not a robot the simulated Shelly can drive" -- bench grasp --world-urdf "$tmp/tiny.urdf"
expect 2 "--tables: '' is not a number" -- study grasp --tables 0.70,
expect 2 "--tables: 'nan' is not a finite number" -- study grasp --tables nan
expect 2 "--tables: 0.1 is outside" -- study grasp --tables 0.1
expect 2 "--attempts: 0 is outside" -- study grasp --attempts 0
fi

echo "$fails failed"
[ "$fails" -eq 0 ]
