#!/usr/bin/env bash
source ~/devwarp/env.sh; export PYTHONPATH=$PWD:$PYTHONPATH
python -c "import xarray, pandas, numpy, h5py, mpi4py, imageio; print('versions', xarray.__version__, pandas.__version__, numpy.__version__, h5py.__version__, mpi4py.__version__)"
command -v mpiexec; nvidia-smi --query-gpu=name,memory.total --format=csv,noheader; echo "commit $(cat .commit)"
T0=$(date +%s)
for s in drop_notex drop sca_logo_tex sca_logo glass; do t=$(date +%s)
  timeout 110 python -m hpcevap.cli bench $s --device cuda --steps 30 --warmup 20 --out $OUT/bench_$s.json > $OUT/bench_$s.txt 2>&1; echo "== bench $s rc $? $(( $(date +%s)-t )) s"; tail -n 12 $OUT/bench_$s.txt
  [ $(( $(date +%s)-T0 )) -gt 300 ] && break
done
export HPCEVAP_PYTHON=$(command -v python) MPIEXEC=$(command -v mpiexec) BASE=/tmp/sweep_tp
t=$(date +%s); timeout 90 jobs/measure_sweep_throughput.sh cuda "1 2 4" > $OUT/tp_nomps.txt 2>&1; echo "== tp rc $? $(( $(date +%s)-t )) s"; tail -5 $OUT/tp_nomps.txt
t=$(date +%s); timeout $(( 480-(t-T0) )) python -m hpcevap.render.bench --device cuda --steps 200 --repeat 3 --size 1280x720 --samples 16 --out $OUT/render_bench.json > $OUT/render_bench.txt 2>&1; echo "== render rc $? $(( $(date +%s)-t )) s"; tail -12 $OUT/render_bench.txt
