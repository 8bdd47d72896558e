#!/bin/bash
# local_slurm.sh: a real single-node SLURM (Debian's slurm-wlm and munge) on localhost,
# in a directory of its own, for tests/cli/slurm.rs (and by hand).
#
#   bash tests/cli/local_slurm.sh start DIR CTLD_PORT SLURMD_PORT
#   export SLURM_CONF=DIR/slurm.conf   # then sbatch, squeue, scontrol, scancel talk to it
#   bash tests/cli/local_slurm.sh stop DIR
#
# start writes DIR/slurm.conf (one node: this host, all its cores and memory; one
# partition; no cgroups, no accounting), makes a munge key, starts munged, slurmctld
# and slurmd (daemons, pid files and logs in DIR) and waits until the node is idle.
# Needs root (slurmd starts jobs as their user) and the binaries munged, slurmctld,
# slurmd (apt-get install slurm-wlm munge; ./scripts/setup.sh does). DIR must be
# searchable by everyone (munged refuses a socket below a private directory).
# stop cancels every job and ends the three daemons it started (by their pid files).
set -euo pipefail

cmd=${1:?start or stop}
dir=$(realpath "${2:?directory}")

stop_pid() {
    local f=$1 pid
    [[ -f "$f" ]] || return 0
    pid=$(cat "$f")
    kill "$pid" 2>/dev/null || return 0
    for _ in $(seq 100); do
        kill -0 "$pid" 2>/dev/null || return 0
        sleep 0.1
    done
    kill -9 "$pid" 2>/dev/null || true
}

if [[ $cmd == stop ]]; then
    export SLURM_CONF=$dir/slurm.conf
    # Every job of this cluster (its jobs' processes end with them).
    jobs=$(squeue -h -o %A 2>/dev/null || true)
    [[ -z "$jobs" ]] || scancel $jobs 2>/dev/null || true
    stop_pid "$dir/slurmd.pid"
    stop_pid "$dir/slurmctld.pid"
    stop_pid "$dir/munged.pid"
    exit 0
fi

[[ $cmd == start ]] || { echo "local_slurm.sh: start or stop, not $cmd" >&2; exit 2; }
ctld_port=${3:?slurmctld port}
slurmd_port=${4:?slurmd port}
for b in munged mungekey slurmctld slurmd sbatch; do
    command -v "$b" >/dev/null || { echo "local_slurm.sh: no $b (apt-get install slurm-wlm munge)" >&2; exit 2; }
done
[[ $(id -u) == 0 ]] || { echo "local_slurm.sh: slurmd needs root" >&2; exit 2; }

host=$(hostname -s)
cpus=$(nproc)
mem=$(awk '/MemTotal/ { print int($2 / 1024) }' /proc/meminfo)
mkdir -p "$dir/state" "$dir/spool"
chmod 755 "$dir"

mungekey -c -f -k "$dir/munge.key" -b 1024
munged --socket="$dir/munge.socket" --key-file="$dir/munge.key" \
    --log-file="$dir/munged.log" --pid-file="$dir/munged.pid" --seed-file="$dir/munged.seed"

cat > "$dir/slurm.conf" <<EOF
ClusterName=vesica-test
SlurmctldHost=$host(127.0.0.1)
SlurmctldPort=$ctld_port
SlurmdPort=$slurmd_port
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
# cred_expire: how long a requeued job waits before it starts again (default 120 s);
# started sooner, slurmd kills it ("Job credential revoked").
AuthInfo=socket=$dir/munge.socket,cred_expire=10
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/slurmctld.log
SlurmdLogFile=$dir/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SwitchType=switch/none
MpiDefault=none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
SchedulerType=sched/builtin
SelectType=select/cons_tres
SelectTypeParameters=CR_Core_Memory
ReturnToService=2
MinJobAge=600
KillWait=10
JobRequeue=1
NodeName=$host NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=local Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF
export SLURM_CONF=$dir/slurm.conf
slurmctld -i
slurmd
for _ in $(seq 300); do
    if [[ $(sinfo -h -N -o %t 2>/dev/null) == idle ]]; then
        exit 0
    fi
    sleep 0.1
done
echo "local_slurm.sh: the node never became idle; sinfo: $(sinfo -N 2>&1)" >&2
tail -n 20 "$dir/slurmctld.log" "$dir/slurmd.log" >&2 || true
exit 1
