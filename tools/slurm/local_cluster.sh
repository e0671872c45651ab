#!/usr/bin/env bash
# A single-node Slurm cluster on this machine (Debian's slurm-wlm 22.05 and munge), for running
# the project's Slurm path for real: its real cores and memory, every daemon's state, logs and
# sockets in one folder, nothing in /etc. Idempotent.
#   bash tools/slurm/local_cluster.sh up       # start munged, slurmctld, slurmd; prints SLURM_CONF
#   bash tools/slurm/local_cluster.sh status
#   bash tools/slurm/local_cluster.sh down     # cancel every job and stop the daemons
# Then: export SLURM_CONF=<the printed path>; sbatch / srun / the submitit launcher use it.
# STATE (default /tmp/skill-builder-slurm) holds it all; INSTALL=1 installs the packages first.
set -euo pipefail
STATE=${STATE:-/tmp/skill-builder-slurm}
CONF=$STATE/slurm.conf
HOST=$(hostname -s)

die() { echo "local_cluster: $*" >&2; exit 2; }

need() {
  if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null; then
    [ "${INSTALL:-0}" = 1 ] || die "slurm-wlm and munge are not installed; run with INSTALL=1 (apt-get install slurm-wlm munge, as root)"
    command -v apt-get >/dev/null || die "no apt-get here: install Slurm 22.05+ and munge by hand"
    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq slurm-wlm munge >/dev/null \
      || die "apt-get install slurm-wlm munge failed"
  fi
}

running() { [ -f "$STATE/$1.pid" ] && kill -0 "$(cat "$STATE/$1.pid")" 2>/dev/null; }

write_conf() {
  local cpus mem
  cpus=$(nproc)
  mem=$(( $(awk '/MemTotal/ {print int($2 / 1024)}' /proc/meminfo) * 9 / 10 ))
  mkdir -p "$STATE/ctld" "$STATE/d" "$STATE/munge"
  cat > "$CONF" <<CONF
ClusterName=skillbuilder
SlurmctldHost=$HOST
SlurmUser=root
SlurmdUser=root
SlurmctldPort=16817
SlurmdPort=16818
AuthType=auth/munge
AuthInfo=socket=$STATE/munge/munge.socket
CredType=cred/munge
StateSaveLocation=$STATE/ctld
SlurmdSpoolDir=$STATE/d
SlurmctldPidFile=$STATE/slurmctld.pid
SlurmdPidFile=$STATE/slurmd.pid
SlurmctldLogFile=$STATE/slurmctld.log
SlurmdLogFile=$STATE/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
MpiDefault=none
SwitchType=switch/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU_Memory
ReturnToService=2
JobRequeue=1
KillWait=10
MinJobAge=300
NodeName=$HOST CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=local Nodes=$HOST Default=YES MaxTime=INFINITE State=UP
CONF
}

up() {
  need
  [ "$(id -u)" = 0 ] || die "the local cluster runs its daemons as root; run as root"
  write_conf
  if ! running munged; then
    [ -f "$STATE/munge/munge.key" ] || { dd if=/dev/urandom of="$STATE/munge/munge.key" bs=1024 count=1 2>/dev/null; chmod 400 "$STATE/munge/munge.key"; }
    munged --force --key-file="$STATE/munge/munge.key" --socket="$STATE/munge/munge.socket" \
      --pid-file="$STATE/munged.pid" --log-file="$STATE/munged.log" --seed-file="$STATE/munge/seed" \
      || die "munged did not start; see $STATE/munged.log"
  fi
  running slurmctld || slurmctld -f "$CONF" || die "slurmctld did not start; see $STATE/slurmctld.log"
  running slurmd || slurmd -f "$CONF" || die "slurmd did not start; see $STATE/slurmd.log"
  for _ in $(seq 60); do
    if SLURM_CONF=$CONF sinfo -h -o '%T' 2>/dev/null | grep -qE '^(idle|mixed|allocated)'; then
      echo "local Slurm cluster up: $(nproc) CPUs on $HOST; export SLURM_CONF=$CONF"
      return 0
    fi
    sleep 1
  done
  die "the node did not come up within 60 s; see $STATE/slurmctld.log and $STATE/slurmd.log"
}

down() {
  if running slurmctld; then SLURM_CONF=$CONF scancel --user="$(id -un)" 2>/dev/null || true; fi
  for daemon in slurmd slurmctld munged; do
    if running "$daemon"; then
      kill "$(cat "$STATE/$daemon.pid")"
      for _ in $(seq 20); do running "$daemon" || break; sleep 0.5; done
    fi
  done
  echo "local Slurm cluster down (state kept in $STATE)"
}

status() {
  running slurmctld && running slurmd || { echo "local Slurm cluster: down"; return 1; }
  SLURM_CONF=$CONF sinfo
}

case "${1:-}" in
  up) up ;;
  down) down ;;
  status) status ;;
  *) die "unknown command '${1:-}'; allowed: up, down, status" ;;
esac
