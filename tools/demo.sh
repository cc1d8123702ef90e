#!/usr/bin/env bash
# The main job: check the examples, then run the thesis's football scenario in the PyBullet
# simulation, headless: four different robots (their generated ROS 2 packages, each in its own
# processes under `tdl launch`), two teams, Play_Ball and Entertain_Humans (examples/football).
set -euo pipefail
cd "$(dirname "$0")/.."
TDL=.venv/bin/tdl
$TDL check examples/
if ! .venv/bin/python -c 'import rclpy, pybullet' >/dev/null 2>&1; then
  echo "demo: rclpy or pybullet is not installed here (ROS=0?): the examples were checked, nothing was simulated"
  exit 0
fi
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( (RANDOM % 101) + 1 ))}"
exec $TDL sim examples/football --mission examples/football/mission.json --build build/sim-football \
  --record build/sim-football/record --timeout 240
