#!/usr/bin/env bash
# A real single-node Slurm cluster on this machine, for CI and for trying the job-array
# script (scripts/slurm/study.sh) without a cluster: munge plus slurmctld and slurmd
# with the host as controller and compute node.
#
#   scripts/slurm/single_node.sh start DIR   # installs slurm-wlm and munge if missing
#   export SLURM_CONF=DIR/slurm.conf          # then sbatch, squeue, scancel work
#   scripts/slurm/single_node.sh stop DIR     # stops the daemons it started
#
# Needs root (the daemons run as root here) and apt for the packages (Debian's slurm-wlm
# 22.05 and munge 0.5).
set -euo pipefail
cmd="${1:?usage: single_node.sh start|stop DIR}"
dir="$(mkdir -p "${2:?usage: single_node.sh start|stop DIR}" && cd "$2" && pwd)"
case "$cmd" in
start)
  if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null; then
    DEBIAN_FRONTEND=noninteractive apt-get install -y -q slurm-wlm munge >"$dir/apt.log"
  fi
  host="$(hostname -s)"
  cpus="$(nproc)"
  mkdir -p "$dir/state" "$dir/spool" "$dir/log" "$dir/munge"
  [ -s /etc/munge/munge.key ] || mungekey --create --keyfile=/etc/munge/munge.key
  chmod 0700 "$dir/munge"
  munged --force --socket="$dir/munge/munge.socket" --pid-file="$dir/munge/munged.pid" \
    --log-file="$dir/log/munged.log" --seed-file="$dir/munge/munged.seed"
  cat >"$dir/slurm.conf" <<CONF
ClusterName=tg
SlurmctldHost=$host
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$dir/munge/munge.socket
CredType=cred/munge
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/log/slurmctld.log
SlurmdLogFile=$dir/log/slurmd.log
SlurmctldPort=6817
SlurmdPort=6818
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerType=sched/backfill
MpiDefault=none
ReturnToService=2
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
NodeName=$host CPUs=$cpus State=UNKNOWN
PartitionName=main Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
  export SLURM_CONF="$dir/slurm.conf"
  slurmctld -f "$SLURM_CONF"
  slurmd -f "$SLURM_CONF"
  for _ in $(seq 60); do
    state="$(sinfo -h -N -o %t 2>/dev/null || true)"
    [ "$state" = idle ] && { echo "slurm: node $host idle ($cpus CPUs), SLURM_CONF=$SLURM_CONF"; exit 0; }
    sleep 1
  done
  echo "slurm: the node did not come up (state '$state'); logs in $dir/log" >&2
  exit 1
  ;;
stop)
  for pid in "$dir/slurmd.pid" "$dir/slurmctld.pid" "$dir/munge/munged.pid"; do
    [ -s "$pid" ] && kill "$(cat "$pid")" 2>/dev/null || true
  done
  ;;
*)
  echo "usage: single_node.sh start|stop DIR" >&2
  exit 2
  ;;
esac
