# shellcheck shell=bash
# A single-node Slurm cluster on this machine, for CI: sourced by
# .ci/slurm_test.sh. Needs root (Debian 12: apt-get installs slurm-wlm and
# munge when missing). Everything lives in $SLURM_CI_DIR (state, spool, logs,
# pid files, munge socket); only the daemons started here are stopped, by
# their pids, never by name.
#
#   slurm_up      install if needed, write slurm.conf, start munged, slurmctld,
#                 slurmd; wait for the node to be idle; exports SLURM_CONF
#   slurm_down    stop the daemons slurm_up started (and wait until they are
#                 gone: a stopped daemon stays a zombie for a few seconds)

SLURM_CI_DIR=${SLURM_CI_DIR:-/tmp/isph-slurm-ci}
SLURM_CI_PIDS=()

slurm_log() { echo "slurm-ci: $*"; }

slurm_install() {
    if command -v sbatch >/dev/null && command -v slurmctld >/dev/null \
        && command -v slurmd >/dev/null && command -v munged >/dev/null; then
        return 0
    fi
    slurm_log "installing slurm-wlm and munge"
    DEBIAN_FRONTEND=noninteractive apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq slurm-wlm munge >/dev/null
}

# The state letter of a process (R, S, Z...), empty when it is gone.
proc_state() {
    local pid=$1
    [ -r "/proc/$pid/stat" ] || return 0
    # the field after "(comm)"
    sed -E 's/^[0-9]+ \(.*\) ([A-Za-z]).*/\1/' "/proc/$pid/stat" 2>/dev/null || true
}

# Wait until a process is gone or a zombie (up to $2 s).
wait_gone() {
    local pid=$1 secs=${2:-30} s
    for _ in $(seq $((secs * 10))); do
        s=$(proc_state "$pid")
        if [ -z "$s" ] || [ "$s" = Z ] || [ "$s" = X ]; then return 0; fi
        sleep 0.1
    done
    return 1
}

# Read a daemon's pid file (written by the daemon once it has forked).
pid_from() {
    local file=$1
    for _ in $(seq 100); do
        if [ -s "$file" ]; then
            cat "$file"
            return 0
        fi
        sleep 0.1
    done
    echo "slurm-ci: $file was not written" >&2
    return 1
}

slurm_up() {
    slurm_install
    local d=$SLURM_CI_DIR host cpus mem
    rm -rf "$d"
    mkdir -p "$d"/{state,spool,log,munge}
    host=$(hostname -s)
    # CPUs and memory as slurmd sees them (memory a little under: slurmd
    # drains a node that has less than configured).
    cpus=$(slurmd -C | sed -nE 's/.*CPUs=([0-9]+).*/\1/p' | head -1)
    mem=$(slurmd -C | sed -nE 's/.*RealMemory=([0-9]+).*/\1/p' | head -1)
    mem=$((mem * 9 / 10))

    # munge: its own socket and pid file here (no systemd-tmpfiles: the
    # folder is made by hand), the key the package installed.
    chown munge:munge "$d/munge"
    chmod 0755 "$d/munge"
    runuser -u munge -- /usr/sbin/munged \
        --socket="$d/munge/munge.socket" \
        --pid-file="$d/munge/munged.pid" \
        --log-file="$d/munge/munged.log" \
        --seed-file="$d/munge/munged.seed" \
        --key-file=/etc/munge/munge.key
    SLURM_CI_PIDS+=("$(pid_from "$d/munge/munged.pid")")

    cat >"$d/slurm.conf" <<EOF
# single-node CI cluster (written by .ci/slurm_cluster.sh)
ClusterName=isphci
SlurmctldHost=$host(127.0.0.1)
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$d/munge/munge.socket
SlurmctldPort=6817
SlurmdPort=6818
StateSaveLocation=$d/state
SlurmdSpoolDir=$d/spool
SlurmctldPidFile=$d/slurmctld.pid
SlurmdPidFile=$d/slurmd.pid
SlurmctldLogFile=$d/log/slurmctld.log
SlurmdLogFile=$d/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerType=sched/backfill
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
JobCompType=jobcomp/none
MpiDefault=none
ReturnToService=2
# a task past its time limit gets SIGTERM, then SIGKILL KillWait s later
KillWait=5
# finished jobs stay visible to scontrol for 10 minutes
MinJobAge=600
NodeName=$host NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=ci Nodes=ALL Default=YES MaxTime=INFINITE State=UP
EOF
    export SLURM_CONF=$d/slurm.conf
    slurmctld -f "$SLURM_CONF"
    SLURM_CI_PIDS+=("$(pid_from "$d/slurmctld.pid")")
    slurmd -f "$SLURM_CONF"
    SLURM_CI_PIDS+=("$(pid_from "$d/slurmd.pid")")
    local state=""
    for _ in $(seq 120); do
        state=$(sinfo -h -N -o '%T' 2>/dev/null | head -1)
        [ "$state" = idle ] && break
        sleep 0.5
    done
    if [ "$state" != idle ]; then
        echo "slurm-ci: node not idle after 60 s (state '$state'); logs:" >&2
        tail -n 30 "$d"/log/*.log "$d"/munge/munged.log >&2 || true
        return 1
    fi
    slurm_log "node $host up: $cpus CPUs, $mem MB (daemons ${SLURM_CI_PIDS[*]})"
}

slurm_down() {
    local pid i
    # reverse order: slurmd, slurmctld, munged
    for ((i = ${#SLURM_CI_PIDS[@]} - 1; i >= 0; i--)); do
        pid=${SLURM_CI_PIDS[$i]}
        [ -n "$pid" ] || continue
        kill -TERM "$pid" 2>/dev/null || true
        if ! wait_gone "$pid" 30; then
            kill -KILL "$pid" 2>/dev/null || true
            wait_gone "$pid" 10 || echo "slurm-ci: process $pid did not end" >&2
        fi
    done
    SLURM_CI_PIDS=()
}
