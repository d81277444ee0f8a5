#!/usr/bin/env bash
# A single-node Slurm cluster on this machine, for testing the sweep scripts:
# `cluster.sh start DIR` installs Debian's slurm-wlm and munge if missing,
# writes DIR/slurm.conf (127.0.0.1 only, this host's CPUs and memory), and
# starts munged, slurmctld and slurmd with their state, logs and pids in DIR;
# `cluster.sh stop DIR` stops them. Needs root (the daemons and apt-get); DIR
# must be reachable by the munge and slurm users (e.g. under /tmp).
# Use the cluster with `export SLURM_CONF=DIR/slurm.conf`.
set -euo pipefail

cmd=${1:?usage: cluster.sh start|stop DIR}
dir=$(realpath -m "${2:?usage: cluster.sh start|stop DIR}")

wait_gone() { # pidfile, bounded wait
    local f=$1 pid
    [[ -f $f ]] || return 0
    pid=$(cat "$f")
    kill -TERM "$pid" 2>/dev/null || true
    for _ in $(seq 100); do kill -0 "$pid" 2>/dev/null || return 0; sleep 0.1; done
    kill -KILL "$pid" 2>/dev/null || true
}

if [[ $cmd == stop ]]; then
    wait_gone "$dir/slurmd.pid"
    wait_gone "$dir/slurmctld.pid"
    wait_gone "$dir/munged.pid"
    exit 0
fi
[[ $cmd == start ]] || { echo "usage: cluster.sh start|stop DIR" >&2; exit 2; }

if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null; then
    echo "[cluster] installing slurm-wlm and munge (Debian)"
    DEBIAN_FRONTEND=noninteractive apt-get install -y -q slurm-wlm munge >/dev/null
fi
mkdir -p "$dir"/{spool-ctld,spool-d,log,munge}
chown slurm:slurm "$dir/spool-ctld" "$dir/log"
chown munge:munge "$dir/munge"
chmod 0755 "$dir" "$dir/munge"

# munge: its own socket and pid in DIR, the key the package made.
su -s /bin/sh munge -c "/usr/sbin/munged --socket=$dir/munge/munge.socket --pid-file=$dir/munge/munged.pid --log-file=$dir/munge/munged.log --seed-file=$dir/munge/munged.seed"
ln -sf "$dir/munge/munged.pid" "$dir/munged.pid"

host=$(hostname -s)
node=$(slurmd -C | head -1 | sed -e "s/^NodeName=[^ ]*/NodeName=$host NodeAddr=127.0.0.1/" -e 's/ RealMemory=[0-9]*//')
mem=$(( $(free -m | awk '/^Mem:/ {print $2}') - 1024 ))
cat > "$dir/slurm.conf" <<CONF
ClusterName=tawdi-test
SlurmctldHost=$host(127.0.0.1)
SlurmUser=slurm
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$dir/munge/munge.socket
MpiDefault=none
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
StateSaveLocation=$dir/spool-ctld
SlurmdSpoolDir=$dir/spool-d
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/log/slurmctld.log
SlurmdLogFile=$dir/log/slurmd.log
SlurmctldPort=6817
SlurmdPort=6818
$node RealMemory=$mem State=UNKNOWN
PartitionName=debug Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
export SLURM_CONF=$dir/slurm.conf
slurmctld
slurmd
for _ in $(seq 150); do
    if sinfo -h -o %t 2>/dev/null | grep -qx idle; then
        echo "[cluster] up: $(sinfo -h -o '%n %c CPUs %t')"
        exit 0
    fi
    sleep 0.2
done
echo "[cluster] the node did not come up in 30 s; logs in $dir/log" >&2
tail -n 20 "$dir"/log/*.log >&2 || true
exit 1
