#!/usr/bin/env bash
# A private single-node Slurm (Debian's slurm-wlm + munge) for testing the job scripts in jobs/.
#
#   jobs/slurm_local.sh start [DIR]   # prints "export SLURM_CONF=DIR/slurm.conf"; sbatch/squeue need it
#   jobs/slurm_local.sh stop  [DIR]
#
# Everything lives in DIR (default /tmp/hpcevap-slurm-$USER): its own munge key and socket, slurm.conf on
# its own ports (HPCEVAP_SLURM_PORT, default 16817, and +1), state, spool and logs, so a system Slurm or
# another test's is untouched. The node advertises HPCEVAP_SLURM_GPUS GPUs (default 1) through a gres.conf
# whose device file is /dev/null, so that GPU requests (--gpus=1) can be submitted on a GPU-less machine;
# jobs then run on the CPU (--device best). Needs root or the slurm user's rights to start slurmd.
set -euo pipefail
cmd=${1:?usage: jobs/slurm_local.sh start|stop [DIR]}
dir=${2:-/tmp/hpcevap-slurm-${USER:-$(id -un)}}
port=${HPCEVAP_SLURM_PORT:-16817}
gpus=${HPCEVAP_SLURM_GPUS:-1}
host=$(hostname -s)

stop() {
  for name in slurmd slurmctld munged; do
    if [[ -f $dir/$name.pid ]]; then
      pid=$(cat "$dir/$name.pid")
      kill "$pid" 2>/dev/null || true
      for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
      rm -f "$dir/$name.pid"
    fi
  done
}

if [[ $cmd == stop ]]; then stop; exit 0; fi
[[ $cmd == start ]] || { echo "usage: jobs/slurm_local.sh start|stop [DIR]" >&2; exit 2; }
for tool in munged slurmctld slurmd sbatch; do
  command -v "$tool" >/dev/null || { echo "slurm_local: $tool not found (apt-get install slurm-wlm munge)" >&2; exit 3; }
done
stop
rm -rf "$dir/state" "$dir/spool"  # a fresh cluster each start: no drained node or old job from a previous one
mkdir -p "$dir"/{state,spool,munge}
chmod 700 "$dir/munge"
[[ -f $dir/munge/munge.key ]] || { dd if=/dev/urandom of="$dir/munge/munge.key" bs=1024 count=1 status=none; chmod 400 "$dir/munge/munge.key"; }
munged --force --socket="$dir/munge/munge.socket" --key-file="$dir/munge/munge.key" \
  --pid-file="$dir/munged.pid" --log-file="$dir/munged.log" --seed-file="$dir/munge/munge.seed"

cpus=$(nproc)
mem=$(awk '/MemTotal/ {print int($2 / 1024 * 0.8)}' /proc/meminfo)
cat > "$dir/slurm.conf" <<EOF
ClusterName=hpcevap-test
SlurmctldHost=$host
SlurmctldPort=$port
SlurmdPort=$((port + 1))
SlurmUser=$(id -un)
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$dir/munge/munge.socket
CredType=cred/munge
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/slurmctld.log
SlurmdLogFile=$dir/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SchedulerType=sched/builtin
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
MpiDefault=none
ReturnToService=2
JobRequeue=1
GresTypes=gpu
SchedulerParameters=enable_user_top
MinJobAge=600
NodeName=$host CPUs=$cpus RealMemory=$mem Gres=gpu:$gpus State=UNKNOWN
PartitionName=test Nodes=$host Default=YES MaxTime=INFINITE State=UP OverSubscribe=FORCE:4
EOF
# one line per advertised card; /dev/null stands in for the device file (no GPU is bound to a job)
for _ in $(seq "$gpus"); do echo "Name=gpu File=/dev/null"; done > "$dir/gres.conf"
export SLURM_CONF=$dir/slurm.conf
slurmctld -f "$SLURM_CONF"
slurmd -f "$SLURM_CONF"
for _ in $(seq 100); do
  state=$(sinfo -h -N -o %t 2>/dev/null || true)
  [[ $state == idle* ]] && break
  sleep 0.2
done
if [[ ${state:-} != idle* ]]; then
  echo "slurm_local: the node did not come up (state '${state:-none}'); see $dir/slurmctld.log, $dir/slurmd.log" >&2
  exit 4
fi
echo "export SLURM_CONF=$SLURM_CONF"
