#!/usr/bin/env bash
# Sweep throughput (instances per hour) with 1..N ranks on one device, optionally with CUDA MPS.
#
#   jobs/measure_sweep_throughput.sh cpu  "1 2"                 # CPU, one rank per core
#   jobs/measure_sweep_throughput.sh cuda "1 2 4"               # N ranks sharing card 0, time-sliced
#   jobs/measure_sweep_throughput.sh cuda "1 2 4" mps           # the same with an MPS daemon
#   PACK=4 jobs/measure_sweep_throughput.sh cuda "1"            # one rank running 4 instances at once
#
# SPEC (default configs/sweeps/drop_plate_humidity_bench.toml), BASE (default runs/throughput), PACK (default
# 1: instances each rank runs at once, hpcevap sweep --pack) and MPIEXEC_FLAGS (passed to mpiexec before -n: Open
# MPI needs "-x PYTHONPATH -x LD_LIBRARY_PATH" where those are set for the ranks) from the environment. Every configuration runs the
# whole sweep afresh into BASE/<device>[-mps][-packK]-<ranks>; the wall time
# is the command's, end to end (start-up, kernel loads, set-up of each instance, writing). A first serial run
# of one instance (--shard 0/1000) warms Warp's kernel cache so that no configuration pays for compiling.
# Prints one line per configuration: ranks, wall_s, instances, instances/hour, speed-up over 1 rank, efficiency (speed-up / ranks).
set -euo pipefail
device=${1:?usage: jobs/measure_sweep_throughput.sh cpu|cuda "RANKS ..." [mps]}
ranks_list=${2:?usage: jobs/measure_sweep_throughput.sh cpu|cuda "RANKS ..." [mps]}
mps=${3:-}
spec=${SPEC:-configs/sweeps/drop_plate_humidity_bench.toml}
base=${BASE:-runs/throughput}
python=${HPCEVAP_PYTHON:-python3}
mpiexec=${MPIEXEC:-$(dirname "$(command -v "$python")")/mpiexec}
here=$(dirname "$(readlink -f "${BASH_SOURCE[0]}")")
if [[ $mps == mps ]]; then
  source "$here/mps.sh"
  mps_start
  trap mps_stop EXIT
fi
pack=${PACK:-1}
tag=$device${mps:+-mps}
[[ $pack == 1 ]] || tag=$tag-pack$pack
"$python" -m hpcevap.cli sweep "$spec" --out "$base/warmup-$tag" --device "$device" --quiet --no-aggregate \
  --shard 0/1000 >/dev/null || true  # one instance: compiles what the others will load
rm -rf "$base/warmup-$tag"
one=
printf '%-6s %-5s %8s %9s %14s %8s %10s\n' device ranks wall_s instances instances/hour speedup efficiency
for n in $ranks_list; do
  out=$base/$tag-$n
  rm -rf "$out"
  t0=$(date +%s.%N)
  if [[ $n == 1 ]]; then
    "$python" -m hpcevap.cli sweep "$spec" --out "$out" --device "$device" --pack "$pack" --quiet \
      --no-aggregate || true
  else
    # shellcheck disable=SC2086  # MPIEXEC_FLAGS is a list of words
    "$mpiexec" ${MPIEXEC_FLAGS:-} -n "$n" "$python" -m hpcevap.cli sweep "$spec" --out "$out" --device "$device" \
      --ranks-per-gpu "$n" --pack "$pack" --quiet --no-aggregate || true
  fi
  t1=$(date +%s.%N)
  done_count=$("$python" -c "import json,sys; m=json.load(open(sys.argv[1])); print(sum(e['status']=='complete' for e in m['instances'].values()))" "$out/sweep.json")
  rate=$("$python" -c "print(f'{$done_count * 3600 / ($t1 - $t0):.1f}')")
  [[ -n $one ]] || one=$rate
  "$python" -c "r=$rate; o=$one; n=$n; print(f'{\"$tag\":<6} {n:<5d} {$t1 - $t0:8.1f} {$done_count:9d} {r:14.1f} {r / o:8.2f} {r / o / n:10.2f}')"
done
