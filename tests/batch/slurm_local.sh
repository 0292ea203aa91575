#!/usr/bin/env bash
# A single-node Slurm on localhost for tests: munged (as user munge, /run/munge), slurmctld and
# slurmd (as root) with a generated slurm.conf under DIR, on ports of their own.
#   slurm_local.sh start DIR   prints the SLURM_CONF path once the node is idle (exit 0),
#                              or exits 3 with a reason when Slurm cannot run here (not root,
#                              packages missing), 1 when it failed to start
#   slurm_local.sh stop DIR    stops the daemons it started
set -uo pipefail
cmd=${1:?start|stop}; dir=${2:?DIR}
conf="$dir/slurm.conf"

stop() {
  for name in slurmd slurmctld; do
    [[ -f "$dir/$name.pid" ]] && kill "$(cat "$dir/$name.pid")" 2>/dev/null
  done
  # munged is shared by every Slurm on the machine: stop it only if this script started it.
  [[ -f "$dir/munged.started" ]] && kill "$(cat /run/munge/munged.pid 2>/dev/null)" 2>/dev/null
  sleep 1
  return 0
}

if [[ $cmd == stop ]]; then stop; exit 0; fi
[[ $(id -u) == 0 ]] || { echo "slurm_local: needs root to start slurmd"; exit 3; }
for tool in munged slurmctld slurmd sbatch sinfo; do
  command -v "$tool" >/dev/null || { echo "slurm_local: $tool not installed (packages slurm-wlm, munge)"; exit 3; }
done
[[ -r /etc/munge/munge.key ]] || { echo "slurm_local: no /etc/munge/munge.key (package munge)"; exit 3; }
mkdir -p "$dir/state" "$dir/spool"

if ! pgrep -x munged >/dev/null; then
  install -d -o munge -g munge -m 0755 /run/munge
  su -s /bin/sh munge -c "munged" || { echo "slurm_local: munged did not start"; exit 1; }
  touch "$dir/munged.started"
fi

port=$((17000 + RANDOM % 2000))
cat > "$conf" <<CONF
ClusterName=dpfacetest
SlurmctldHost=localhost
SlurmctldPort=$port
SlurmdPort=$((port + 1))
AuthType=auth/munge
SlurmUser=root
SlurmdUser=root
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/slurmctld.log
SlurmdLogFile=$dir/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerType=sched/builtin
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
MpiDefault=none
ReturnToService=2
NodeName=localhost NodeAddr=127.0.0.1 CPUs=$(nproc) State=UNKNOWN
PartitionName=debug Nodes=localhost Default=YES MaxTime=INFINITE State=UP
CONF
export SLURM_CONF="$conf"
slurmctld -f "$conf" || { echo "slurm_local: slurmctld did not start (see $dir/slurmctld.log)"; stop; exit 1; }
slurmd -f "$conf" -N localhost || { echo "slurm_local: slurmd did not start (see $dir/slurmd.log)"; stop; exit 1; }
for _ in $(seq 60); do
  state=$(sinfo -h -N -o %T 2>/dev/null | head -1)
  [[ $state == idle ]] && { echo "$conf"; exit 0; }
  sleep 0.5
done
echo "slurm_local: the node did not become idle (state '${state:-none}'; see $dir/slurmd.log)"
stop
exit 1
