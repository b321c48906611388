#!/usr/bin/env bash
# Sets up .venv if needed (scripts/bootstrap.sh), then runs the main job: one paper task (discrete 3-D)
# learned with PI^BB-CMA through ROS 2 (learner, coordinator, executor and recorder as separate
# processes, localhost-only DDS), recorded to runs/quickstart.mcap, then analysed from that file
# (tables and plots in runs/quickstart/).  Extra arguments go to scripts/run_pipeline.py.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
bash scripts/bootstrap.sh
source scripts/env.sh
mkdir -p runs
# --overwrite: the quickstart replaces its own recording of an earlier quickstart
echo "quickstart: python scripts/run_pipeline.py --task discrete_3d --variant pibb-cma --updates 1000 --record runs/quickstart.mcap --overwrite $*"
python scripts/run_pipeline.py --task discrete_3d --variant pibb-cma --updates 1000 --record runs/quickstart.mcap --overwrite "$@"
echo
echo "quickstart: python scripts/analyse_runs.py runs/quickstart.mcap --out runs/quickstart"
python scripts/analyse_runs.py runs/quickstart.mcap --out runs/quickstart
