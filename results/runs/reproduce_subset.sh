#!/usr/bin/env bash
# What ran for results/ on 2026-12-15 after reproduce.sh's standing studies: the full sweep
# under the original conventions proved too long for the session (fallen rollouts run to the
# time limit at ~8 s each, results/README.md), so it was cancelled, and the reaching sweeps ran
# on every 5th original target (results/runs/targets_every_5th.json, 20 targets), first under
# the original conventions, then under the paper's. Same data folder as reproduce.sh.
# Usage: results/runs/reproduce_subset.sh [DATA_DIR]   (from the checkout, after `make`)
set -euo pipefail
cd "$(dirname "$0")/../.."
export TCOPT_DATA_DIR=${1:-/tmp/tcopt-results} MUJOCO_GL=osmesa
export TCOPT_API_URL=http://127.0.0.1:8712
PATH="$PWD/.venv/bin:$PATH"
runs=results/runs
targets=$runs/targets_every_5th.json

tcopt up --workers 2 --port 8712 --no-dashboard > "$TCOPT_DATA_DIR/up2.log" 2>&1 &
stack=$!
trap 'kill -INT $stack 2>/dev/null; kill $sampler 2>/dev/null; wait $stack 2>/dev/null' EXIT
until curl -sf "$TCOPT_API_URL/health" > /dev/null; do sleep 1; done
while true; do echo "$(date -u +%T) $(cut -d' ' -f1-3 /proc/loadavg)"; sleep 30; done \
    >> "$runs/load.log" &
sampler=$!

stamp() { echo "$(date -u +%T) $*" | tee -a "$runs/timeline.log"; }
token=$(cat "$TCOPT_DATA_DIR/api_token")
curl -sf -X POST -H "Authorization: Bearer $token" "$TCOPT_API_URL/sweeps/1/cancel" > /dev/null
stamp "sweep 1 cancelled"
stamp "reaching sweep, 20 targets, original conventions"
tcopt sweep reaching --targets "$targets" --solvers bo,cmaes --cost-convention original \
    --bo-preset original --name "original conventions, every 5th target" --follow
stamp "reaching sweep, 20 targets, paper conventions"
tcopt sweep reaching --targets "$targets" --solvers bo,cmaes --cost-convention paper \
    --name "paper conventions, every 5th target" --follow
stamp "done"

tcopt report 2 --beside 3 --out results/reaching_20targets
tcopt export 2 --format csv --out results/reaching_20targets/export.csv
tcopt export 3 --format csv --out results/reaching_20targets/export_paper.csv
tcopt report --standing 1 2 3 4 --out results/standing
