#!/usr/bin/env bash
# The runs behind results/: through one embedded stack (`tcopt up`, 2 workers), one after the
# other so that each wall time is its own: the four sit-to-stand studies (original cost
# convention, BO's original preset), the 100-target reaching sweep under the original
# conventions, then under the paper's (eq. 12, BO's skopt preset); then the reports.
# Usage: [PARTS="standing original paper"] results/runs/reproduce.sh [DATA_DIR]
#   (from the checkout, after `make`); PARTS picks the runs (default all three), the reports
#   are written for the parts run.
set -euo pipefail
cd "$(dirname "$0")/../.."
export TCOPT_DATA_DIR=${1:-/tmp/tcopt-results} MUJOCO_GL=osmesa
export TCOPT_API_URL=http://127.0.0.1:8712
PATH="$PWD/.venv/bin:$PATH"
runs=results/runs
mkdir -p "$TCOPT_DATA_DIR"
# A new database starts the logs afresh; parts run later into the same one append to them.
[ -s "$TCOPT_DATA_DIR/tcopt.db" ] || for log in sweeps timeline load; do : > "$runs/$log.log"; done

tcopt up --workers 2 --port 8712 --no-dashboard > "$TCOPT_DATA_DIR/up.log" 2>&1 &
stack=$!
trap 'kill -INT $stack 2>/dev/null; kill $sampler 2>/dev/null; wait $stack 2>/dev/null' EXIT
until curl -sf "$TCOPT_API_URL/health" > /dev/null; do sleep 1; done
while true; do echo "$(date -u +%T) $(cut -d' ' -f1-3 /proc/loadavg)"; sleep 30; done \
    >> "$runs/load.log" &
sampler=$!

stamp() { echo "$(date -u +%T) $*" | tee -a "$runs/timeline.log"; }
parts=" ${PARTS:-standing original paper} "
part() { [[ "$parts" == *" $1 "* ]]; }
# The four standing studies at once (BO asks one point at a time: two studies keep both
# workers busy), then each sweep alone.
ids=()
if part standing; then
    stamp "standing studies"
    for solver in bo cmaes; do
        preset=(); [ "$solver" = bo ] && preset=(--bo-preset original)
        for support in "" --support; do
            ids+=("$(tcopt submit standing --solver "$solver" $support --cost-convention original \
                "${preset[@]}" --name "standing $solver${support:+ support}" | sed -n 's/^study \([0-9]*\).*/\1/p')")
        done
    done
    for id in "${ids[@]}"; do tcopt status "$id" --follow; done
fi
# A sweep's id is read from its "sweep N submitted" line, so parts run at different times
# into one DATA_DIR still find each other (the report shows the latest of each beside).
sweep() {  # NAME ARGS...: submit and follow to the end
    local name=$1; shift
    tcopt sweep reaching --targets original --solvers bo,cmaes "$@" --name "$name" --follow \
        | tee -a "$runs/sweeps.log"
}
latest() { sed -n "s/^sweep \([0-9]*\) submitted: .*($1)\$/\1/p" "$runs/sweeps.log" | tail -1; }
if part original; then
    stamp "reaching sweep, original conventions"
    sweep "original conventions" --cost-convention original --bo-preset original
fi
if part paper; then
    stamp "reaching sweep, paper conventions"
    sweep "paper conventions" --cost-convention paper
fi
original=$(latest "original conventions"); paper=$(latest "paper conventions")
stamp "done"

if [ -n "$original" ]; then
    beside=(); [ -n "$paper" ] && beside=(--beside "$paper")
    tcopt report "$original" "${beside[@]}" --out results/reaching
    tcopt export "$original" --format csv --out results/reaching/export.csv
fi
[ -n "$paper" ] && tcopt export "$paper" --format csv --out results/reaching/export_paper.csv
if part standing; then tcopt report --standing "${ids[@]}" --out results/standing; fi
