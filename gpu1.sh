#!/usr/bin/env bash
# early GPU measurements (untracked helper script for the coordinator)
source ~/devwarp/env.sh; export PYTHONPATH=$PWD:$PYTHONPATH
python -c "import xarray, pandas, numpy, h5py, mpi4py, imageio; print('versions', xarray.__version__, pandas.__version__, numpy.__version__, h5py.__version__, mpi4py.__version__)"
command -v mpiexec; nvidia-smi --query-gpu=name,memory.total --format=csv,noheader
git_commit=$(cat .commit 2>/dev/null); echo "commit $git_commit"
export HPCEVAP_PYTHON=$(command -v python) MPIEXEC=$(command -v mpiexec) BASE=/tmp/sweep_tp
t=$(date +%s)
timeout 170 jobs/measure_sweep_throughput.sh cuda "1 2 4" > $OUT/tp_nomps.txt 2>&1; echo "tp rc $? $(( $(date +%s)-t )) s"; cat $OUT/tp_nomps.txt | tail -6
t=$(date +%s)
timeout 150 jobs/measure_sweep_throughput.sh cuda "1 2 4" mps > $OUT/tp_mps.txt 2>&1; echo "mps rc $? $(( $(date +%s)-t )) s"; cat $OUT/tp_mps.txt | tail -6
t=$(date +%s)
timeout 170 python -m hpcevap.render.bench --device cuda --steps 400 --repeat 3 --size 1280x720 --samples 16 --out $OUT/render_bench.json > $OUT/render_bench.txt 2>&1; echo "render rc $? $(( $(date +%s)-t )) s"; tail -15 $OUT/render_bench.txt
