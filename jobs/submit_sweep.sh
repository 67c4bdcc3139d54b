#!/usr/bin/env bash
# Submit a sweep and its aggregation, the latter as a dependent job that starts once the sweep succeeded.
#
#   jobs/submit_sweep.sh mpi   SPEC DIR [sbatch options for the sweep job ...]
#   jobs/submit_sweep.sh array SPEC DIR [sbatch options, e.g. --array=0-7 --gpus=1 ...]
#
# Prints the two job ids. afterok: the aggregation runs when every task of the sweep job ended with 0; a
# requeued job (exit 75 on a time limit) keeps the dependency until it finally ends. A sweep with a failed
# instance exits 1 and the aggregation is never started: fix or --retry-failed, or aggregate by hand.
set -euo pipefail
mode=${1:?usage: jobs/submit_sweep.sh mpi|array SPEC DIR [sbatch options]}
spec=${2:?spec}
out=${3:?dir}
shift 3
here=$(dirname "$(readlink -f "${BASH_SOURCE[0]}")")
case $mode in
  mpi) script=$here/sweep.sbatch ;;
  array) script=$here/sweep_array.sbatch ;;
  *) echo "submit_sweep: mode must be mpi or array" >&2; exit 2 ;;
esac
sweep_id=$(sbatch --parsable "$@" "$script" "$spec" "$out")
sweep_id=${sweep_id%%;*}
agg_id=$(sbatch --parsable --dependency=afterok:"$sweep_id" "$here/aggregate.sbatch" "$out")
echo "sweep job $sweep_id, aggregation job $agg_id (afterok:$sweep_id)"
