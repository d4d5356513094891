#!/usr/bin/env bash
# A one-node Slurm cluster on this machine, for the tests of `--executor slurm`:
#   scripts/slurm-cluster.sh start DIR   installs slurmctld, slurmd and munge (Debian
#                                        packages) when missing, writes DIR/slurm.conf and
#                                        starts the daemons
#   scripts/slurm-cluster.sh stop DIR    stops them (by the pids recorded under DIR)
# The cluster's commands (sbatch, squeue, scancel) find it with SLURM_CONF=DIR/slurm.conf;
# nothing under /etc/slurm is touched, and its ports (6917, 6918) are not Slurm's defaults.
# Needs root. The node has this machine's cores and one partition, `debug`, the default.
# Accounting is off: a job's state is read with squeue and scontrol.
set -euo pipefail

cmd=${1:?usage: slurm-cluster.sh start|stop DIR}
dir=${2:?usage: slurm-cluster.sh start|stop DIR}
mkdir -p "$dir"
dir=$(cd "$dir" && pwd)

stop() {
    for pidfile in "$dir"/slurmd.pid "$dir"/slurmctld.pid; do
        if [[ -f $pidfile ]]; then
            kill "$(cat "$pidfile")" 2>/dev/null || true
            rm -f "$pidfile"
        fi
    done
    if [[ -f $dir/munged.pid ]]; then
        kill "$(cat "$dir/munged.pid")" 2>/dev/null || true
        rm -f "$dir/munged.pid"
    fi
}

if [[ $cmd == stop ]]; then
    stop
    exit 0
fi
[[ $cmd == start ]] || { echo "usage: slurm-cluster.sh start|stop DIR" >&2; exit 2; }
[[ $(id -u) == 0 ]] || { echo "slurm-cluster.sh: needs root" >&2; exit 1; }

if ! command -v slurmctld >/dev/null || ! command -v slurmd >/dev/null || ! command -v munged >/dev/null; then
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq >/dev/null
    apt-get install -y -qq --no-install-recommends slurmctld slurmd slurm-client munge >/dev/null
fi

# munge: one key, one daemon, its socket where the Slurm daemons look for it.
if [[ ! -s /etc/munge/munge.key ]]; then
    mkdir -p /etc/munge
    head -c 1024 /dev/urandom > /etc/munge/munge.key
fi
chown munge:munge /etc/munge/munge.key
chmod 400 /etc/munge/munge.key
mkdir -p /run/munge /var/lib/munge /var/log/munge
chown munge:munge /run/munge /var/lib/munge /var/log/munge
if ! pgrep -x munged >/dev/null; then
    runuser -u munge -- munged
    for _ in $(seq 1 50); do
        pgrep -x munged > "$dir/munged.pid" && break
        sleep 0.1
    done
fi

host=$(hostname -s)
mkdir -p "$dir/state" "$dir/spool"
export SLURM_CONF=$dir/slurm.conf
cat > "$SLURM_CONF" <<EOF
ClusterName=uav
SlurmctldHost=$host
SlurmUser=root
SlurmctldPort=6917
SlurmdPort=6918
AuthType=auth/munge
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/slurmctld.log
SlurmdLogFile=$dir/slurmd.log
ReturnToService=2
MinJobAge=3600
KillWait=10
# A test cluster: schedule at every event (by default a batch job waits up to 3 s for a
# scheduling pass, and passes are at least 2 s apart).
SchedulerParameters=sched_min_interval=0,batch_sched_delay=0
NodeName=$host CPUs=$(nproc) RealMemory=$(( $(awk '/MemTotal/ {print $2}' /proc/meminfo) / 1024 * 8 / 10 )) State=UNKNOWN
PartitionName=debug Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF
slurmctld
slurmd
for _ in $(seq 1 100); do
    if sinfo -h -o %T 2>/dev/null | grep -qx idle; then
        exit 0
    fi
    sleep 0.2
done
echo "slurm-cluster.sh: the node did not come up; logs in $dir" >&2
exit 1
