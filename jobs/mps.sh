#!/usr/bin/env bash
# CUDA MPS for ranks that share a card: without it N processes on one GPU time-slice it (N = 2, 4, 8 gave
# 0.79x the throughput of one process on an H200); with it their kernels run concurrently.
#   source jobs/mps.sh; mps_start; ...; mps_stop       (jobs/sweep.sbatch does this with HPCEVAP_MPS=1)
#   jobs/mps.sh start | stop                            (by hand, e.g. on a workstation)
# The pipe and log directories are private to the job (CUDA_MPS_PIPE_DIRECTORY), so that two jobs on one
# node do not share a daemon; processes started after mps_start in this environment use it.
mps_start() {
  local base=${HPCEVAP_MPS_DIR:-${TMPDIR:-/tmp}/hpcevap-mps-${SLURM_JOB_ID:-$$}}
  export CUDA_MPS_PIPE_DIRECTORY=$base/pipe CUDA_MPS_LOG_DIRECTORY=$base/log
  mkdir -p "$CUDA_MPS_PIPE_DIRECTORY" "$CUDA_MPS_LOG_DIRECTORY"
  if ! command -v nvidia-cuda-mps-control >/dev/null; then
    echo "mps: nvidia-cuda-mps-control not found; ranks sharing a card will time-slice it" >&2
    return 0
  fi
  nvidia-cuda-mps-control -d && echo "mps: daemon started ($CUDA_MPS_PIPE_DIRECTORY)"
}
mps_stop() {
  command -v nvidia-cuda-mps-control >/dev/null && [[ -n ${CUDA_MPS_PIPE_DIRECTORY:-} ]] || return 0
  echo quit | nvidia-cuda-mps-control && echo "mps: daemon stopped"
}
if [[ ${BASH_SOURCE[0]} == "$0" ]]; then
  case ${1:-} in
    start) mps_start; echo "export CUDA_MPS_PIPE_DIRECTORY=$CUDA_MPS_PIPE_DIRECTORY CUDA_MPS_LOG_DIRECTORY=$CUDA_MPS_LOG_DIRECTORY" ;;
    stop) mps_stop ;;
    *) echo "usage: jobs/mps.sh start|stop" >&2; exit 2 ;;
  esac
fi
