#!/usr/bin/env bash
# One hpcevap run on one GPU, resumable across Slurm time limits.
#
#   sbatch --gpus=1 jobs/run_scene.sbatch configs/scenes/drop.toml runs/drop [--set key=value ...]
#   sbatch jobs/run_scene.sbatch configs/scenes/humid_box.toml runs/humid_box       # CPU-only partition
#
# GPUs are requested on the command line, so that the script also submits where there is no GPU gres; the
# device is HPCEVAP_DEVICE (default best: the GPU the job was given, else the CPU). HPCEVAP: the command.
#
# Slurm sends SIGTERM 120 s before the limit (--signal below); hpcevap writes checkpoint.h5 and exits 75,
# and this script requeues the job, which resumes from the checkpoint. A SIGTERM during set-up is also 75,
# with no checkpoint: the requeued job starts again. Exit statuses: docs/run-safety.md. Cost: see
# docs/performance.md.
#SBATCH --job-name=hpcevap
#SBATCH --cpus-per-task=1
#SBATCH --time=02:00:00
#SBATCH --signal=B:TERM@120
#SBATCH --requeue
#SBATCH --open-mode=append
set -uo pipefail
scene=${1:?usage: sbatch jobs/run_scene.sbatch SCENE RUN_DIR [hpcevap options]}
out=${2:?usage: sbatch jobs/run_scene.sbatch SCENE RUN_DIR [hpcevap options]}
shift 2
hpcevap=${HPCEVAP:-hpcevap}
# --overwrite replaces an earlier run only once this job's run has written its first record; a SIGTERM
# before that (or a requeue after a node failure) restores the earlier run, whose checkpoint.h5 a requeued
# segment must not resume. So the first segment notes which diagnostics.nc the earlier run had (inode and
# mtime, kept by hpcevap's move aside and back) in $pending; while that file is still the one there, every
# segment starts afresh with --overwrite; once it has changed, this job's run owns the directory and later
# segments resume it.
args=() overwrite=0
for a in "$@"; do
  if [[ $a == --overwrite ]]; then overwrite=1; else args+=("$a"); fi
done
pending=$out/.hpcevap-sbatch-overwrite
identity() { stat -c '%i %y' "$out/diagnostics.nc" 2>/dev/null; }
if ((overwrite)) && [[ ${SLURM_RESTART_COUNT:-0} -eq 0 ]]; then
  if [[ -f $out/diagnostics.nc ]]; then identity >"$pending"; else rm -f "$pending"; fi
fi
mode=()
if [[ -f $pending && "$(identity)" == "$(cat "$pending")" ]]; then
  mode=(--overwrite)  # the earlier run is still there: this job's run has not begun
elif [[ -f $out/checkpoint.h5 ]]; then
  rm -f "$pending"
  mode=(--resume)
elif ((overwrite)); then
  rm -f "$pending"
  mode=(--overwrite)  # nothing to resume (a SIGTERM during set-up of a run into an empty directory)
fi
# Run in the background so that the batch shell receives the signal and passes it on.
"$hpcevap" run "$scene" --device "${HPCEVAP_DEVICE:-best}" --out "$out" --quiet ${mode[@]+"${mode[@]}"} ${args[@]+"${args[@]}"} &
pid=$!
trap 'kill -TERM $pid 2>/dev/null' TERM
wait $pid; status=$?
while kill -0 $pid 2>/dev/null; do wait $pid; status=$?; done
if [[ $status -eq 75 ]]; then
  echo "hpcevap stopped early with a checkpoint; requeueing ${SLURM_JOB_ID:-}"
  scontrol requeue "${SLURM_JOB_ID}"
  exit 0
fi
[[ -f $pending && "$(identity)" != "$(cat "$pending")" ]] && rm -f "$pending"  # the run replaced it
exit $status
