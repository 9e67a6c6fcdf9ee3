#!/usr/bin/env bash
# A one-node Slurm cluster on this machine, without systemd, every file
# under DIR. For tests and CI; a real cluster needs none of this.
#
#   cluster.sh start DIR    install slurm-wlm and munge if sbatch is missing
#                           (apt-get, needs root), write DIR/slurm.conf, start
#                           munged, slurmctld and slurmd, and wait until the
#                           node is idle; starts only what is not running
#   cluster.sh stop DIR     cancel the cluster's jobs, then stop the three
#                           daemons by the PIDs in their pid files under DIR
#   cluster.sh status DIR   which daemons run, sinfo, squeue; exit 0 when all
#                           three run, 3 otherwise
#
# Clients find the cluster through SLURM_CONF: after start,
#   export SLURM_CONF=DIR/slurm.conf      (or: . DIR/env.sh)
#
# Layout of DIR: slurm.conf, env.sh; munge/ (its own key, socket, pid, log,
# seed: a system munged, if any, is left alone); state/ (StateSaveLocation);
# spool/ (SlurmdSpoolDir); log/slurmctld.log, log/slurmd.log;
# run/slurmctld.pid, run/slurmd.pid.
#
# Environment:
#   CLUSTER_TIMEOUT  seconds start waits for the node to be idle (60)
#   SLURMCTLD_PORT   slurmctld's port (6817)
#   SLURMD_PORT      slurmd's port (6818)
# Both ports must be free: a second cluster on the same machine needs others.
set -euo pipefail

usage() {
  echo "usage: $0 start|stop|status DIR" >&2
  exit 2
}
[ $# -eq 2 ] || usage
cmd=$1
case $cmd in start | stop | status) ;; *) usage ;; esac
DIR=$(realpath -m -- "$2")

host=$(hostname -s)
conf=$DIR/slurm.conf
sock=$DIR/munge/munge.socket.2
timeout=${CLUSTER_TIMEOUT:-60}
export SLURM_CONF=$conf

log() { echo "cluster: $*" >&2; }
die() {
  echo "cluster: error: $*" >&2
  exit 1
}

# alive PID: the process exists and is not a zombie (a daemon killed here
# stays a zombie until PID 1 reaps it, which can take a while).
alive() {
  local stat
  stat=$(cat "/proc/$1/stat" 2>/dev/null) || return 1
  stat=${stat##*) }
  [ "${stat%% *}" != Z ]
}

# pid_of NAME FILE: the PID in FILE if a live process named NAME has it.
pid_of() {
  local pid
  [ -s "$2" ] || return 1
  pid=$(tr -dc 0-9 <"$2")
  [ -n "$pid" ] && alive "$pid" || return 1
  [ "$(cat "/proc/$pid/comm" 2>/dev/null)" = "$1" ] || return 1
  echo "$pid"
}

running() { pid_of "$1" "$2" >/dev/null; }

# The three daemons and their pid files.
MUNGED_PID=$DIR/munge/munged.pid
CTLD_PID=$DIR/run/slurmctld.pid
SLURMD_PID=$DIR/run/slurmd.pid

# node_state: the node's state as sinfo prints it (idle, mixed, down*, ...).
node_state() {
  sinfo -h -N -n "$host" -o '%T' 2>/dev/null | head -n1
}

install_if_missing() {
  local c missing=0
  for c in sbatch sinfo squeue scancel slurmctld slurmd munged munge unmunge; do
    command -v "$c" >/dev/null 2>&1 || missing=1
  done
  [ $missing -eq 0 ] && return 0
  [ "$(id -u)" -eq 0 ] || die "slurm-wlm and munge are not installed, and installing them needs root"
  log "installing slurm-wlm and munge"
  export DEBIAN_FRONTEND=noninteractive
  apt-get install -y -q slurm-wlm munge >/dev/null ||
    { apt-get update -q >/dev/null && apt-get install -y -q slurm-wlm munge >/dev/null; } ||
    die "apt-get install slurm-wlm munge failed"
}

start_munged() {
  if running munged "$MUNGED_PID"; then
    return 0
  fi
  # A unix socket path has at most 107 bytes.
  [ ${#sock} -le 100 ] || die "DIR is too long for a unix socket path: $sock"
  mkdir -p "$DIR/munge"
  chmod 700 "$DIR/munge"
  if [ "$(stat -c %s "$DIR/munge/munge.key" 2>/dev/null || echo 0)" -ne 1024 ]; then
    rm -f "$DIR/munge/munge.key"
    dd if=/dev/urandom of="$DIR/munge/munge.key" bs=1024 count=1 status=none
  fi
  chmod 400 "$DIR/munge/munge.key"
  rm -f "$sock" "$sock.lock"
  # --force: munged would otherwise refuse to run as root.
  munged --force --socket="$sock" --key-file="$DIR/munge/munge.key" \
    --pid-file="$MUNGED_PID" --log-file="$DIR/munge/munged.log" \
    --seed-file="$DIR/munge/munged.seed" ||
    die "munged did not start; see $DIR/munge/munged.log"
  for _ in $(seq 1 50); do
    if munge -n -S "$sock" 2>/dev/null | unmunge -S "$sock" >/dev/null 2>&1; then
      return 0
    fi
    sleep 0.1
  done
  die "munged does not answer on $sock; see $DIR/munge/munged.log"
}

write_conf() {
  local cpus mem
  cpus=$(nproc)
  # 90% of the memory: a node that reports less than RealMemory is drained.
  mem=$(awk '/^MemTotal:/ { printf "%d", $2 / 1024 * 0.9 }' /proc/meminfo)
  mkdir -p "$DIR/state" "$DIR/spool" "$DIR/log" "$DIR/run"
  cat >"$conf.part" <<EOF
# Written by deploy/slurm/cluster.sh: a one-node cluster, state under $DIR.
ClusterName=tvapf
SlurmctldHost=$host(127.0.0.1)
SlurmctldPort=${SLURMCTLD_PORT:-6817}
SlurmdPort=${SLURMD_PORT:-6818}
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$sock
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
ReturnToService=2
# Start jobs as soon as they can run (the default delays batch jobs up to 3 s).
SchedulerParameters=batch_sched_delay=0
MpiDefault=none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
MailProg=/bin/true
StateSaveLocation=$DIR/state
SlurmdSpoolDir=$DIR/spool
SlurmctldPidFile=$CTLD_PID
SlurmdPidFile=$SLURMD_PID
SlurmctldLogFile=$DIR/log/slurmctld.log
SlurmdLogFile=$DIR/log/slurmd.log
NodeName=$host NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=main Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF
  mv "$conf.part" "$conf"
  echo "export SLURM_CONF=$conf" >"$DIR/env.sh"
}

show_failure() {
  echo "--- sinfo -R" >&2
  sinfo -R 2>&1 | sed 's/^/  /' >&2 || true
  local f
  for f in "$DIR/log/slurmctld.log" "$DIR/log/slurmd.log" "$DIR/munge/munged.log"; do
    [ -f "$f" ] || continue
    echo "--- last lines of $f" >&2
    tail -n 15 "$f" | sed 's/^/  /' >&2
  done
}

# port_free PORT: nothing listens on 127.0.0.1:PORT.
port_free() {
  ! (exec 3<>"/dev/tcp/127.0.0.1/$1") 2>/dev/null
}

do_start() {
  [ "$(id -u)" -eq 0 ] || die "start needs root (SlurmUser=root, SlurmdUser=root)"
  install_if_missing
  mkdir -p "$DIR"
  running slurmctld "$CTLD_PID" || port_free "${SLURMCTLD_PORT:-6817}" ||
    die "port ${SLURMCTLD_PORT:-6817} is in use (another cluster?): stop it, or set SLURMCTLD_PORT and SLURMD_PORT"
  running slurmd "$SLURMD_PID" || port_free "${SLURMD_PORT:-6818}" ||
    die "port ${SLURMD_PORT:-6818} is in use (another cluster?): stop it, or set SLURMCTLD_PORT and SLURMD_PORT"
  start_munged
  if ! running slurmctld "$CTLD_PID" && ! running slurmd "$SLURMD_PID"; then
    write_conf
  elif [ ! -f "$conf" ]; then
    die "daemons run but $conf is missing; run: $0 stop $DIR"
  fi
  if ! running slurmctld "$CTLD_PID"; then
    log "starting slurmctld"
    slurmctld -f "$conf" || { show_failure; die "slurmctld did not start"; }
  fi
  if ! running slurmd "$SLURMD_PID"; then
    log "starting slurmd"
    slurmd -f "$conf" || { show_failure; die "slurmd did not start"; }
  fi
  local t0 state=""
  t0=$(date +%s)
  while :; do
    state=$(node_state || true)
    case $state in idle | mixed | allocated) break ;; esac
    if ! running slurmctld "$CTLD_PID" || ! running slurmd "$SLURMD_PID"; then
      show_failure
      die "slurmctld or slurmd exited"
    fi
    if [ $(($(date +%s) - t0)) -ge "$timeout" ]; then
      show_failure
      die "node $host is '${state:-unknown}', not idle, after ${timeout}s"
    fi
    sleep 0.5
  done
  log "node $host is $state ($(sinfo -h -N -n "$host" -o '%c CPUs')); Slurm $(sinfo -V | awk '{print $2}')"
  echo "export SLURM_CONF=$conf"
}

# stop_daemon NAME PIDFILE: TERM, then KILL after 15 s.
stop_daemon() {
  local pid
  pid=$(pid_of "$1" "$2") || { rm -f "$2"; return 0; }
  log "stopping $1 (pid $pid)"
  kill -TERM "$pid" 2>/dev/null || true
  for _ in $(seq 1 150); do
    alive "$pid" || break
    sleep 0.1
  done
  if alive "$pid"; then
    log "$1 (pid $pid) ignored TERM; killing it"
    kill -KILL "$pid" 2>/dev/null || true
    sleep 0.2
  fi
  rm -f "$2"
}

do_stop() {
  if running slurmctld "$CTLD_PID"; then
    local jobs
    jobs=$(squeue -h -o '%A' 2>/dev/null | sort -u | tr '\n' ' ' || true)
    if [ -n "${jobs// /}" ]; then
      log "cancelling jobs $jobs"
      # shellcheck disable=SC2086
      scancel $jobs 2>/dev/null || true
      for _ in $(seq 1 60); do
        [ -z "$(squeue -h -o '%A' 2>/dev/null)" ] && break
        sleep 0.5
      done
    fi
  fi
  stop_daemon slurmd "$SLURMD_PID"
  stop_daemon slurmctld "$CTLD_PID"
  stop_daemon munged "$MUNGED_PID"
  rm -f "$sock" "$sock.lock"
}

do_status() {
  local name file pid all=0
  for name in munged slurmctld slurmd; do
    case $name in
      munged) file=$MUNGED_PID ;;
      slurmctld) file=$CTLD_PID ;;
      slurmd) file=$SLURMD_PID ;;
    esac
    if pid=$(pid_of "$name" "$file"); then
      echo "$name: running (pid $pid)"
    else
      echo "$name: stopped"
      all=3
    fi
  done
  if running slurmctld "$CTLD_PID"; then
    echo "export SLURM_CONF=$conf"
    sinfo -N -o '%N %T %c %m' || true
    squeue || true
  fi
  return $all
}

case $cmd in
  start) do_start ;;
  stop) do_stop ;;
  status) do_status ;;
esac
