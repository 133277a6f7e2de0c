#!/usr/bin/env bash
# A real single-node SLURM cluster on this machine, for `make test-slurm` and for trying
# hydra/launcher=slurm by hand. Needs root (apt-get, daemons) on Debian/Ubuntu.
#
#   scripts/slurm_local.sh start    # install if missing, configure, start munge + slurmctld + slurmd,
#                                   # wait until the node is idle (a second start is a no-op)
#   scripts/slurm_local.sh status   # what runs, and the sinfo line
#   scripts/slurm_local.sh stop     # cancel its jobs, stop exactly the daemons it started (pid files)
#
# Everything lives under $VLMRM_SLURM_DIR (default /tmp/vlmrm-slurm): slurm.conf, the munge key
# and socket, state, spool, logs and pid files; no system daemon or /etc/munge is touched.
# Clients find the cluster through SLURM_CONF=$VLMRM_SLURM_DIR/slurm.conf (printed by start;
# the Makefile exports it); when /etc/slurm/slurm.conf does not exist it is linked there too,
# so sinfo/sbatch work without it (stop removes that link again).
set -euo pipefail

DIR="${VLMRM_SLURM_DIR:-/tmp/vlmrm-slurm}"
PORT="${VLMRM_SLURM_PORT:-6817}"  # slurmctld; slurmd uses PORT+1
CONF="$DIR/slurm.conf"
ETC_CONF=/etc/slurm/slurm.conf
MUNGE_SOCKET="$DIR/munge/munge.socket.2"
export SLURM_CONF="$CONF"

say() { echo "[slurm_local] $*"; }
fail() { echo "[slurm_local] FAILED: $*" >&2; exit 1; }

# pid from a pid file, if that process is alive and is the named program (not a reused pid)
live_pid() {
    local file="$1" prog="$2" pid
    [[ -f "$file" ]] || return 1
    pid="$(tr -dc '0-9' <"$file")"
    [[ -n "$pid" ]] && kill -0 "$pid" 2>/dev/null || return 1
    [[ "$(cat "/proc/$pid/comm" 2>/dev/null)" == "$prog" ]] || return 1
    echo "$pid"
}

install_packages() {
    local missing=()
    for cmd in slurmctld slurmd sbatch munged; do
        command -v "$cmd" >/dev/null || [[ -x "/usr/sbin/$cmd" ]] || missing+=("$cmd")
    done
    [[ ${#missing[@]} -eq 0 ]] && return 0
    [[ "$(id -u)" == 0 ]] || fail "missing ${missing[*]}; run as root to install slurmctld slurmd slurm-client munge"
    say "installing slurmctld slurmd slurm-client munge (missing: ${missing[*]})"
    # The packages' postinst must not start system daemons: we run our own, under $DIR.
    local policy=/usr/sbin/policy-rc.d added_policy=0
    if [[ ! -e "$policy" ]]; then
        printf '#!/bin/sh\nexit 101\n' >"$policy" && chmod 755 "$policy" && added_policy=1
    fi
    local ok=0  # --no-install-recommends: the daemons need none of the -dev and database plugins
    DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends slurmctld slurmd slurm-client munge >"$DIR/apt.log" 2>&1 \
        || { DEBIAN_FRONTEND=noninteractive apt-get update -q >>"$DIR/apt.log" 2>&1 \
             && DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends slurmctld slurmd slurm-client munge \
                >>"$DIR/apt.log" 2>&1; } || ok=1
    [[ "$added_policy" == 1 ]] && rm -f "$policy"
    [[ "$ok" == 0 ]] || fail "apt-get install failed (log: $DIR/apt.log)"
}

write_config() {
    local host node mem
    host="$(hostname -s)"
    # slurmd -C: this host's CPUs/sockets/cores/threads and memory, as slurmd will report them.
    node="$(/usr/sbin/slurmd -C | head -n 1)"
    [[ "$node" == NodeName=* ]] || fail "slurmd -C printed '$node'"
    # A little under the measured memory, so the node never registers below its config (it would drain).
    mem="$(sed -n 's/.*RealMemory=\([0-9]*\).*/\1/p' <<<"$node")"
    node="$(sed "s/RealMemory=[0-9]*/RealMemory=$((mem * 9 / 10))/" <<<"$node")"
    cat >"$CONF.tmp" <<CONF
# Written by scripts/slurm_local.sh: a one-node test cluster ($host). Do not edit; rerun start.
ClusterName=vlmrm
SlurmctldHost=$host
SlurmctldPort=$PORT
SlurmdPort=$((PORT + 1))
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$MUNGE_SOCKET
CredType=cred/munge
MpiDefault=none
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
StateSaveLocation=$DIR/state
SlurmdSpoolDir=$DIR/spool
SlurmctldPidFile=$DIR/run/slurmctld.pid
SlurmdPidFile=$DIR/run/slurmd.pid
SlurmctldLogFile=$DIR/log/slurmctld.log
SlurmdLogFile=$DIR/log/slurmd.log
# Finished jobs stay visible to squeue/scontrol for 10 minutes (no accounting database here).
MinJobAge=600
# Seconds between scancel's SIGTERM and SIGKILL: room for a checkpoint.
KillWait=30
$node
PartitionName=debug Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
    mv "$CONF.tmp" "$CONF"
}

start_munge() {
    if live_pid "$DIR/munge/munged.pid" munged >/dev/null; then return 0; fi
    local key="$DIR/munge/munge.key"
    if [[ ! -s "$key" ]]; then
        dd if=/dev/urandom of="$key.tmp" bs=1024 count=1 status=none
        mv "$key.tmp" "$key"
    fi
    chown -R munge:munge "$DIR/munge"
    chmod 755 "$DIR/munge"  # munged wants its socket dir searchable by all, writable only by itself
    chmod 400 "$key"
    say "starting munged"
    su -s /bin/sh munge -c "/usr/sbin/munged --key-file=$key --socket=$MUNGE_SOCKET \
        --pid-file=$DIR/munge/munged.pid --log-file=$DIR/munge/munged.log --seed-file=$DIR/munge/munged.seed" \
        || fail "munged did not start (log: $DIR/munge/munged.log)"
    munge -S "$MUNGE_SOCKET" -n | unmunge -S "$MUNGE_SOCKET" >/dev/null || fail "munge -n | unmunge failed"
}

node_state() { sinfo -h -N -o '%T' 2>/dev/null | head -n 1; }

start() {
    mkdir -p "$DIR"/{munge,state,spool,log,run}
    chmod 755 "$DIR"
    install_packages
    if live_pid "$DIR/run/slurmctld.pid" slurmctld >/dev/null && live_pid "$DIR/run/slurmd.pid" slurmd >/dev/null \
        && live_pid "$DIR/munge/munged.pid" munged >/dev/null; then
        say "already running: $(node_state) (SLURM_CONF=$CONF)"
        return 0
    fi
    [[ "$(id -u)" == 0 ]] || fail "run as root (the daemons run as root and munge)"
    stop_daemons quiet  # a half-started cluster from before: start over
    write_config
    if [[ ! -e "$ETC_CONF" ]]; then
        mkdir -p "$(dirname "$ETC_CONF")" && ln -s "$CONF" "$ETC_CONF"
    fi
    start_munge
    say "starting slurmctld and slurmd"
    # -c: a cold start (no jobs left from an earlier session of this test cluster)
    /usr/sbin/slurmctld -c -f "$CONF" || fail "slurmctld did not start (log: $DIR/log/slurmctld.log)"
    /usr/sbin/slurmd -f "$CONF" || fail "slurmd did not start (log: $DIR/log/slurmd.log)"
    local state=""
    for _ in $(seq 1 60); do
        state="$(node_state)"
        [[ "$state" == idle ]] && break
        sleep 0.5
    done
    [[ "$state" == idle ]] || fail "node state '$state' after 30 s (logs: $DIR/log/)"
    say "up: node $(hostname -s) idle in partition debug; export SLURM_CONF=$CONF"
}

stop_pid() {  # stop_pid <pid file> <program>: SIGTERM, then SIGKILL after 10 s
    local pid
    pid="$(live_pid "$1" "$2")" || return 0
    kill -TERM "$pid"
    for _ in $(seq 1 50); do kill -0 "$pid" 2>/dev/null || return 0; sleep 0.2; done
    kill -KILL "$pid" 2>/dev/null || true
}

stop_daemons() {
    local quiet="${1:-}"
    if live_pid "$DIR/run/slurmctld.pid" slurmctld >/dev/null; then
        # this cluster's own jobs first (through SLURM, so their steps get SIGTERM and KillWait)
        scancel --full --quiet --partition=debug 2>/dev/null || true
        for _ in $(seq 1 50); do [[ -z "$(squeue -h -t R,CG -o %i 2>/dev/null)" ]] && break; sleep 0.2; done
    fi
    stop_pid "$DIR/run/slurmd.pid" slurmd
    stop_pid "$DIR/run/slurmctld.pid" slurmctld
    stop_pid "$DIR/munge/munged.pid" munged
    if [[ -L "$ETC_CONF" && "$(readlink "$ETC_CONF")" == "$CONF" ]]; then rm -f "$ETC_CONF"; fi
    [[ -n "$quiet" ]] || say "stopped"
}

status() {
    local any=0 pid
    for spec in "run/slurmctld.pid slurmctld" "run/slurmd.pid slurmd" "munge/munged.pid munged"; do
        set -- $spec
        if pid="$(live_pid "$DIR/$1" "$2")"; then say "$2 running (pid $pid)"; any=1; else say "$2 not running"; fi
    done
    [[ "$any" == 1 ]] && say "sinfo: $(sinfo -h -o '%P %a %D %T %N' 2>/dev/null || echo unreachable)"
    live_pid "$DIR/run/slurmctld.pid" slurmctld >/dev/null && live_pid "$DIR/run/slurmd.pid" slurmd >/dev/null
}

case "${1:-}" in
    start) start ;;
    stop) stop_daemons ;;
    status) status ;;
    *) echo "usage: $0 start|stop|status" >&2; exit 2 ;;
esac
