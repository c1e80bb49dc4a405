# A one-node Slurm cluster on localhost for the integration test `tests/slurm.rs`.
# Sourced by .ci/run (as root): `slurm_up` installs Debian's slurm-wlm and munge when missing,
# starts munged, slurmctld and slurmd and waits for the node to be idle; `slurm_down` stops
# them by their pid files. The configuration lives under $SLURM_RUN (exported as SLURM_CONF, so
# /etc/slurm is not touched). A failure to start is reported, not fatal: the test then fails
# under CI=true and names the reason.

SLURM_RUN=/run/flapstack-slurm
SLURM_PIDS=()

slurm_log_tail() {
  for f in "$SLURM_RUN"/log/*.log; do
    [ -f "$f" ] && { echo "--- $f"; tail -n 20 "$f"; }
  done
}

slurm_up() {
  if command -v sinfo >/dev/null 2>&1 && timeout 5 sinfo -h -o %t 2>/dev/null | grep -Eq 'idle|mix|alloc'; then
    echo "slurm: using the running cluster ($(sinfo -h -o '%P %D %t' | head -n 1))"
    return 0
  fi
  if ! command -v slurmctld >/dev/null 2>&1 || ! command -v munged >/dev/null 2>&1; then
    echo "== installing slurm-wlm and munge (Debian packages) for the Slurm test"
    (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq slurm-wlm munge >/dev/null) \
      || { echo "slurm: slurm-wlm/munge could not be installed; the Slurm test will report it"; return 0; }
  fi
  mkdir -p "$SLURM_RUN"/log "$SLURM_RUN"/state "$SLURM_RUN"/spool /run/munge
  chown munge:munge /run/munge
  chmod 0755 /run/munge
  if [ ! -s /etc/munge/munge.key ]; then
    (command -v mungekey >/dev/null && mungekey --create --force) \
      || dd if=/dev/urandom of=/etc/munge/munge.key bs=1 count=1024 2>/dev/null
    chown munge:munge /etc/munge/munge.key
    chmod 0400 /etc/munge/munge.key
  fi
  cat >"$SLURM_RUN/slurm.conf" <<EOF
ClusterName=flapstack-ci
SlurmctldHost=localhost
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
# Without proctrack/linuxproc and task/none jobs "complete" with exit 0 but run nothing here.
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerType=sched/backfill
MailProg=/bin/true
ReturnToService=2
SlurmctldPidFile=$SLURM_RUN/slurmctld.pid
SlurmdPidFile=$SLURM_RUN/slurmd.pid
StateSaveLocation=$SLURM_RUN/state
SlurmdSpoolDir=$SLURM_RUN/spool
SlurmctldLogFile=$SLURM_RUN/log/slurmctld.log
SlurmdLogFile=$SLURM_RUN/log/slurmd.log
NodeName=localhost NodeAddr=127.0.0.1 CPUs=$(nproc) State=UNKNOWN
PartitionName=ci Nodes=localhost Default=YES MaxTime=INFINITE State=UP
EOF
  export SLURM_CONF="$SLURM_RUN/slurm.conf"
  echo "== starting munged, slurmctld, slurmd (one node, $(nproc) CPUs)"
  runuser -u munge -- munged --pid-file=/run/munge/munged.pid \
    || { echo "slurm: munged did not start"; return 0; }
  SLURM_PIDS+=(/run/munge/munged.pid)
  slurmctld -i || { echo "slurm: slurmctld did not start"; slurm_log_tail; return 0; }
  SLURM_PIDS+=("$SLURM_RUN/slurmctld.pid")
  slurmd -N localhost || { echo "slurm: slurmd did not start"; slurm_log_tail; return 0; }
  SLURM_PIDS+=("$SLURM_RUN/slurmd.pid")
  for _ in $(seq 1 60); do
    if timeout 5 sinfo -h -o %t 2>/dev/null | grep -q idle; then
      echo "slurm: node idle: $(sinfo -h -o '%P %D %t %c')"
      return 0
    fi
    sleep 0.5
  done
  echo "slurm: the node did not become idle: $(timeout 5 sinfo -h -o '%t %E' 2>&1)"
  slurm_log_tail
}

# Stop what slurm_up started, newest first, by pid file; wait up to 10 s for each.
slurm_down() {
  local i pid
  for ((i = ${#SLURM_PIDS[@]} - 1; i >= 0; i--)); do
    [ -s "${SLURM_PIDS[$i]}" ] || continue
    pid=$(cat "${SLURM_PIDS[$i]}")
    kill "$pid" 2>/dev/null || continue
    for _ in $(seq 1 100); do
      kill -0 "$pid" 2>/dev/null || break
      sleep 0.1
    done
  done
  SLURM_PIDS=()
}
