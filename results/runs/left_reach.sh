#!/usr/bin/env bash
# The left-hand reach (core/data/specs/left_reach.yaml, 6 parameters) through one embedded
# stack (`tcopt up`, 2 workers): CMA-ES, BO (skopt preset) and BO (the original preset), all
# three at once, under the spec's own cost convention (original); then the report.
# Usage: results/runs/left_reach.sh [DATA_DIR]   (from the checkout, after `make`)
set -euo pipefail
cd "$(dirname "$0")/../.."
export TCOPT_DATA_DIR=${1:-/tmp/tcopt-left-reach} MUJOCO_GL=osmesa
export TCOPT_API_URL=http://127.0.0.1:8713
PATH="$PWD/.venv/bin:$PATH"
spec=core/data/specs/left_reach.yaml
mkdir -p "$TCOPT_DATA_DIR"

tcopt up --workers 2 --port 8713 --no-dashboard > "$TCOPT_DATA_DIR/up.log" 2>&1 &
stack=$!
trap 'kill -INT $stack 2>/dev/null; wait $stack 2>/dev/null' EXIT
until curl -sf "$TCOPT_API_URL/health" > /dev/null; do sleep 1; done

start=$(date +%s)
ids=()
for args in "--solver cmaes" "--solver bo" "--solver bo --bo-preset original"; do
    ids+=("$(tcopt submit --spec "$spec" $args --name "left reach ${args#--solver }" \
        | sed -n 's/^study \([0-9]*\).*/\1/p')")
done
for id in "${ids[@]}"; do tcopt status "$id" --follow; done
echo "three studies in $(( $(date +%s) - start )) s" | tee results/runs/left_reach.log
tcopt report --spec "${ids[@]}" --out results/left_reach
