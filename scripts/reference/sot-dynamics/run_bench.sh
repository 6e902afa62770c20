#!/usr/bin/env bash
# Builds bench.cpp against the C++ prefix shipped in the `pin` wheel and runs it on HRP-2.
# Usage: scripts/reference/sot-dynamics/run_bench.sh [VENV]   (default VENV: .venv)
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../../.." && pwd)
venv=${1:-$root/.venv}
prefix=$("$venv/bin/python" -c 'import cmeel, os; print(os.path.join(os.path.dirname(cmeel.__file__), "..", "cmeel.prefix"))' 2>/dev/null || echo "$venv/lib/python3.11/site-packages/cmeel.prefix")
"$venv/bin/python" "$here/export_cpp_model.py"
out=${TMPDIR:-/tmp}/pinocchio-bench
g++ -O3 -DNDEBUG -std=c++17 -DPINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION -DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS -DBOOST_MPL_LIMIT_LIST_SIZE=30 -DBOOST_MPL_LIMIT_VECTOR_SIZE=30 \
  -I"$prefix/include" -I"$prefix/include/eigen3" -I"$prefix/include/urdfdom_headers" "$here/bench.cpp" -o "$out" \
  -L"$prefix/lib" -lpinocchio_default -Wl,-rpath,"$prefix/lib"
"$out" "$root/models/hrp2/hrp2.urdf"
