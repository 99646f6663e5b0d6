#!/usr/bin/env bash
# Set-up + the default job: the default grasp-a-cup task (executor/tasks/grasp_mug.task) on the
# simulated Shelly — look (head camera -> OctoMap, table, mug and handle), grasp the mug by its
# handle (grasp candidates, planning around the table, visual servo on the hand's tag, tool-axis
# approach, fingers closing until they touch), lift it 10 cm. Outputs go to build/grasp_mug/.
# The exit status is the task's: 0 success, 1 a step failed or the world robot touched something
# it should not have (see README, "The executor and the grasp task": the default task succeeds,
# servo error 0.36 mm / 0.0012 rad and grasp error 0.67 mm, within issue 10's 1 mm / 0.01 rad
# and 3 mm).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/build.sh shelly  # the command line only: the tests are scripts/test.sh's
SHELLY=./build/executor/shelly
mkdir -p build/grasp_mug
status=0
$SHELLY run executor/tasks/grasp_mug.task --out build/grasp_mug \
  --report build/grasp_mug/report.json --html build/grasp_mug/replay.html || status=$?
echo "outputs: build/grasp_mug/ (camera.png, scene.png, map.bt, trajectory.csv, world_trajectory.csv, report.json, replay.html; the look's look_view_K.png and look_points.xyz)"
if [ "$status" -ne 0 ]; then
  echo "the default task did not succeed (exit $status); see README.md, 'The executor and the grasp task'" >&2
fi
exit "$status"
