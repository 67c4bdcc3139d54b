#!/usr/bin/env bash
# Aggregate a sweep directory into DIR/sweep.nc (python -m postprocess.aggregate; no GPU, no solver).
# Submit it after the sweep with --dependency=afterok:<job id> (jobs/submit_sweep.sh).
#   sbatch --dependency=afterok:1234 jobs/aggregate.sbatch runs/sweeps/drop
# Variables: HPCEVAP_PYTHON (default python3, the one hpcevap is installed in).
#SBATCH --job-name=hpcevap-aggregate
#SBATCH --ntasks=1
#SBATCH --cpus-per-task=1
#SBATCH --time=00:30:00
set -euo pipefail
out=${1:?usage: sbatch jobs/aggregate.sbatch DIR}
exec "${HPCEVAP_PYTHON:-python3}" -m postprocess.aggregate "$out"
