#!/usr/bin/env bash
# Regenerate the bundled synthetic logs (deterministic: fixed seeds).  See bags/README.md.
set -euo pipefail
cd "$(dirname "$0")"
PY="${PY:-../.venv/bin/python}"
rm -rf planar_30mm_cable spatial_40mm_gravity_tip
"$PY" -m softarm_ros.synthetic planar_30mm_cable --arm planar_30mm \
  --scene planar_30mm_cable.scene.yaml --channels right --peaks-kpa 90 --trials 3 --seed 1
"$PY" -m softarm_ros.synthetic spatial_40mm_gravity_tip --arm spatial_40mm \
  --scene spatial_40mm_gravity_tip.scene.yaml --channels a1 a5 --peaks-kpa 90 45 \
  --trials 3 --layout pose_array --tip-force 0 0 -0.29 --seed 2
