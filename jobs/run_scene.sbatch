#!/usr/bin/env bash
# One hpcevap run on one GPU, resumable across Slurm time limits.
#
#   sbatch jobs/run_scene.sbatch configs/scenes/drop.toml runs/drop [--set key=value ...]
#
# Slurm sends SIGTERM 120 s before the limit (--signal below); hpcevap writes checkpoint.h5 and exits 75,
# and this script requeues the job, which resumes from the checkpoint. A SIGTERM during set-up is also 75,
# with no checkpoint: the requeued job starts again. Exit statuses: docs/run-safety.md. Cost: see
# docs/performance.md.
#SBATCH --job-name=hpcevap
#SBATCH --gpus=1
#SBATCH --cpus-per-task=4
#SBATCH --time=02:00:00
#SBATCH --signal=B:TERM@120
#SBATCH --requeue
#SBATCH --open-mode=append
set -uo pipefail
scene=${1:?usage: sbatch jobs/run_scene.sbatch SCENE RUN_DIR [hpcevap options]}
out=${2:?usage: sbatch jobs/run_scene.sbatch SCENE RUN_DIR [hpcevap options]}
shift 2
hpcevap=${HPCEVAP:-hpcevap}
resume=()
[[ -f $out/checkpoint.h5 ]] && resume=(--resume)
# Run in the background so that the batch shell receives the signal and passes it on.
"$hpcevap" run "$scene" --device cuda --out "$out" --quiet "${resume[@]}" "$@" &
pid=$!
trap 'kill -TERM $pid 2>/dev/null' TERM
wait $pid; status=$?
while kill -0 $pid 2>/dev/null; do wait $pid; status=$?; done
if [[ $status -eq 75 ]]; then
  echo "hpcevap stopped early with a checkpoint; requeueing ${SLURM_JOB_ID:-}"
  scontrol requeue "${SLURM_JOB_ID}"
  exit 0
fi
exit $status
