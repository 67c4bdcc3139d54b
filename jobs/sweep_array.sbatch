#!/usr/bin/env bash
# A sweep as a job array: array task I of N runs shard I/N of the instances (`hpcevap sweep --shard I/N`,
# the cost-sorted list dealt out round-robin, so shards are disjoint and of similar cost), each with its own
# manifest DIR/sweep.shard-I-of-N.json. Aggregate afterwards with a dependent job (jobs/submit_sweep.sh
# does both):
#
#   sbatch --array=0-7 --gpus=1 jobs/sweep_array.sbatch configs/sweeps/drop_plate_humidity.toml runs/sweeps/drop
#   sbatch --dependency=afterok:<array job id> jobs/aggregate.sbatch runs/sweeps/drop
#
# Keep the --array range the same on every submission of one DIR (the shard count is part of each manifest's
# name). Any evenly spaced range works (0-7, 1-8, 0-14:2): task I of the range runs shard I; a list that is
# not a range (--array=1,2,7) is refused. A task stopped by its time limit checkpoints, exits 75 and is requeued like jobs/sweep.sbatch.
# Variables: HPCEVAP, HPCEVAP_DEVICE as in jobs/sweep.sbatch.
#SBATCH --job-name=hpcevap-shard
#SBATCH --array=0-3
#SBATCH --ntasks=1
#SBATCH --cpus-per-task=1
#SBATCH --time=04:00:00
#SBATCH --signal=B:TERM@120
#SBATCH --requeue
#SBATCH --open-mode=append
set -uo pipefail
spec=${1:?usage: sbatch jobs/sweep_array.sbatch SPEC DIR [hpcevap sweep options]}
out=${2:?usage: sbatch jobs/sweep_array.sbatch SPEC DIR [hpcevap sweep options]}
shift 2
hpcevap=${HPCEVAP:-hpcevap}
id=${SLURM_ARRAY_TASK_ID:?not an array task}
count=${SLURM_ARRAY_TASK_COUNT:?not an array task}
min=${SLURM_ARRAY_TASK_MIN:-0} max=${SLURM_ARRAY_TASK_MAX:-$((count - 1))} step=${SLURM_ARRAY_TASK_STEP:-1}
if (( (id - min) % step != 0 || (max - min) / step + 1 != count )); then
  echo "sweep_array.sbatch: error: --array must be an evenly spaced range (0-7, 1-8, 0-14:2); got" \
    "task $id of $count from $min to $max step $step" >&2
  exit 2
fi
shard="$(( (id - min) / step ))/$count"
"$hpcevap" sweep "$spec" --out "$out" --shard "$shard" --no-aggregate --quiet \
  --device "${HPCEVAP_DEVICE:-best}" "$@" &
pid=$!
trap 'kill -TERM $pid 2>/dev/null' TERM
wait $pid; status=$?
while kill -0 $pid 2>/dev/null; do wait $pid; status=$?; done
echo "shard $shard: hpcevap sweep exited $status"
if [[ $status -eq 75 ]]; then
  scontrol requeue "${SLURM_JOB_ID}"
  exit 0
fi
exit $status
