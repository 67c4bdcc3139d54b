#!/usr/bin/env bash
# A sweep as one MPI job: every task is one rank of `hpcevap sweep` (ranks take instances dynamically,
# largest first; every rank computes). Resumable across time limits: Slurm sends SIGTERM to every task
# 120 s before the limit (--signal below, no B:), each rank checkpoints its running instance, the sweep
# writes DIR/sweep.json and exits 75, and this script requeues the job, which continues where it stopped.
#
#   sbatch --gpus-per-task=1 jobs/sweep.sbatch configs/sweeps/drop_plate_humidity.toml runs/sweeps/drop
#   sbatch --ntasks=8 jobs/sweep.sbatch SPEC DIR [--retry-failed] [--force]      # CPU-only partition
#   HPCEVAP_MPS=1 HPCEVAP_RANKS_PER_GPU=4 sbatch --ntasks=4 --gpus=1 jobs/sweep.sbatch SPEC DIR
#   sbatch --ntasks=1 --gpus=1 jobs/sweep.sbatch SPEC DIR --pack 4    # 4 instances at once in one rank
#
# GPUs are requested on the command line (a partition without GPUs takes the script as it is); each rank
# binds to card (node-local rank / HPCEVAP_RANKS_PER_GPU) of what it sees, or the CPU where it sees none.
# Variables:
#   HPCEVAP                 the hpcevap command (default: hpcevap on PATH)
#   HPCEVAP_DEVICE          --device (default best: a GPU per rank where there are GPUs, else the CPU)
#   HPCEVAP_RANKS_PER_GPU   ranks sharing one card (default 1); above 1 start MPS (HPCEVAP_MPS=1)
#   HPCEVAP_MPS             1: start a CUDA MPS daemon for this job on this node, stop it at the end
#   HPCEVAP_JOBS            the jobs/ folder with mps.sh (default: jobs/ of the submission folder)
#   HPCEVAP_SRUN_MPI        srun's --mpi plugin (default pmi2, which PyPI's mpich and most site MPIs speak)
# The aggregate DIR/sweep.nc is written at the end of the sweep; jobs/aggregate.sbatch redoes it.
#SBATCH --job-name=hpcevap-sweep
#SBATCH --ntasks=4
#SBATCH --cpus-per-task=1
#SBATCH --time=04:00:00
#SBATCH --signal=TERM@120
#SBATCH --requeue
#SBATCH --open-mode=append
set -uo pipefail
spec=${1:?usage: sbatch jobs/sweep.sbatch SPEC DIR [hpcevap sweep options]}
out=${2:?usage: sbatch jobs/sweep.sbatch SPEC DIR [hpcevap sweep options]}
shift 2
hpcevap=${HPCEVAP:-hpcevap}
# sbatch runs a copy of this script from its spool: find jobs/mps.sh from the submission folder
here=${HPCEVAP_JOBS:-${SLURM_SUBMIT_DIR:-.}/jobs}
if [[ ${HPCEVAP_MPS:-0} == 1 ]]; then
  source "$here/mps.sh"
  mps_start
  trap mps_stop EXIT
fi
srun --mpi="${HPCEVAP_SRUN_MPI:-pmi2}" "$hpcevap" sweep "$spec" --out "$out" --quiet \
  --device "${HPCEVAP_DEVICE:-best}" --ranks-per-gpu "${HPCEVAP_RANKS_PER_GPU:-1}" "$@" &
pid=$!
# scancel (and a B: signal) reach this shell: pass them on to the step
trap 'kill -TERM $pid 2>/dev/null' TERM
wait $pid; status=$?
while kill -0 $pid 2>/dev/null; do wait $pid; status=$?; done
echo "hpcevap sweep exited $status (0 complete, 1 some instance failed, 2 bad input, 75 stopped early)"
if [[ $status -eq 75 ]]; then
  echo "requeueing ${SLURM_JOB_ID:-} to continue the sweep"
  scontrol requeue "${SLURM_JOB_ID}"
  exit 0
fi
exit $status
