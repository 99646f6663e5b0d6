#!/usr/bin/env bash
# The binary finds the robot files from its own location, not from a path compiled in:
#   install: `cmake --install BUILD --prefix P` -> P/bin/shelly reads P/share/shelly/...
#   copy:    a tree laid out like the source tree (T/build/executor/shelly, T/meshes/shelly)
# and both run from an unrelated folder with no $SHELLY_URDF.
# Usage: relocation_test.sh install|copy CMAKE BUILD_DIR PATH/TO/shelly SOURCE_DIR
set -u
mode="$1" cmake="$2" build="$3" shelly="$4" source="$5"
unset SHELLY_URDF
fails=0
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
fail() { echo "FAIL: $*"; fails=$((fails + 1)); }
# run CODE PATTERN -- BINARY ARGS...: from $tmp/elsewhere; exit CODE and output matching PATTERN.
run() {
  local code="$1" pattern="$2"; shift 3
  local out rc
  out=$(cd "$tmp/elsewhere" && "$@" 2>&1); rc=$?
  if [ "$rc" != "$code" ] || ! grep -qE -- "$pattern" <<<"$out"; then
    fail "$* -> rc $rc (want $code and /$pattern/), output:"; echo "$out"
  else
    echo "ok: $* -> $rc"
  fi
}
mkdir "$tmp/elsewhere"
# The answer of the build tree's binary at home, to compare with.
want=$(cd "$tmp/elsewhere" && "$shelly" fk --config home) || { echo "FAIL: $shelly fk"; exit 1; }

if [ "$mode" = install ]; then
  prefix="$tmp/prefix"
  "$cmake" --install "$build" --prefix "$prefix" >"$tmp/install.log" 2>&1 \
    || { fail "cmake --install"; cat "$tmp/install.log"; }
  for f in bin/shelly share/shelly/shelly.urdf share/shelly/shelly.acm share/shelly/stl/base_link.stl; do
    [ -e "$prefix/$f" ] || fail "not installed: $f"
  done
  bin="$prefix/bin/shelly"
  data="$prefix/share/shelly"
else
  tree="$tmp/tree"
  mkdir -p "$tree/build/executor" "$tree/meshes"
  cp "$shelly" "$tree/build/executor/shelly"
  cp -r "$source/meshes/shelly" "$tree/meshes/shelly"
  bin="$tree/build/executor/shelly"
  data="$tree/meshes/shelly"
fi

out=$(cd "$tmp/elsewhere" && "$bin" fk --config home 2>&1); rc=$?
if [ "$rc" != 0 ] || [ "$out" != "$want" ]; then
  fail "$bin fk --config home -> rc $rc: '$out' (want '$want')"
else
  echo "ok: $bin fk --config home -> $out"
fi
run 0 "free: distance" -- "$bin" check                 # meshes and the ACM next to the URDF
run 0 "converged" -- "$bin" ik --xyz 0.30 -0.25 0.80
# The files it found are the relocated ones: without them it says where it looked.
mv "$data" "$data.moved"
run 3 "no robot description found next to .*\(tried .*$(basename "$data")/shelly.urdf" -- "$bin" fk
# ... and --urdf and $SHELLY_URDF still override.
run 0 "grabPositionHandR in base_link" -- "$bin" fk --urdf "$data.moved/shelly.urdf"
run 0 "grabPositionHandR in base_link" -- env SHELLY_URDF="$data.moved/shelly.urdf" "$bin" fk
echo "$fails failed"
[ "$fails" -eq 0 ]
