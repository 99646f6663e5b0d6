#!/usr/bin/env bash
# Set-up + the default job. Until the grasp-a-cup task exists, the default job is a demo of
# what exists: the right hand reaching above a table with the three IK target types, then the
# simulated head camera's frames through the self-filter into an OctoMap, the table and cup
# found in them, and the hand's AprilTag.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/build.sh
SHELLY=./build/executor/shelly
echo "== POSE6D: hand at (0.30, -0.25, 0.80) m in base_link, rpy (0, pi/2, 0)"
$SHELLY ik --xyz 0.30 -0.25 0.80 --rpy 0 1.5708 0
echo "== ALIGNAXIS: point the hand's z axis forward (+x), position free"
$SHELLY ik --align 0 0 1 --to 1 0 0
echo "== ADVANCEAXIS: from the POSE6D answer above, approach 5 cm forward keeping the orientation"
$SHELLY ik --advance 1 0 0 --distance 0.05 \
  --seed-config -0.0845774,-0.1411467,0.0130246,1.4819878,-0.2125310,-1.5656090,-0.0707900
echo "== Perception: three simulated RGB-D frames of the tabletop -> self-filtered OctoMap, table and cup"
$SHELLY simulate build/demo_frames --frames 3 --force   # --force: replace the frames of a previous run
$SHELLY map build/demo_frames
echo "== The hand's AprilTag in the first frame"
$SHELLY tag build/demo_frames/0000.color.png
