#!/bin/bash
# Alternates walk-sim's and MuJoCo's standing benchmarks three times (docs/benchmarks/walk-sim.md).
set -e
cd "$(dirname "$0")/../../.."
export CARGO_TARGET_DIR=${CARGO_TARGET_DIR:-/tmp/target-walk-sim}
PY=${PY:-/tmp/venv-walk-sim/bin/python}
cargo build --release -q -p walk-sim --example profile_step --example export_standing
for round in 1 2 3; do
  uptime
  for t in flat gravel; do "$CARGO_TARGET_DIR/release/examples/profile_step" "$t"; done
  (cd scripts/reference/walk-sim && OMP_NUM_THREADS=1 "$PY" bench_mujoco.py)
done
