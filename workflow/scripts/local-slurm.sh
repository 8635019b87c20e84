#!/usr/bin/env bash
# A single-node SLURM on this machine (Debian's slurm-wlm + munge), for `make test-cluster` and for trying
# `snakemake --profile workflow/profiles/slurm` without a cluster. Must run as root (slurmd launches jobs).
#
#   workflow/scripts/local-slurm.sh start    # installs the packages if missing, starts munged, slurmctld, slurmd
#   eval "$(workflow/scripts/local-slurm.sh env)"   # SLURM_CONF for sbatch/squeue/snakemake in this shell
#   workflow/scripts/local-slurm.sh stop     # stops the daemons this script started, nothing else
#
# Everything (config, munge key and socket, spool, logs, pid files) lives in $ROADSENSE_SLURM_DIR
# (default /tmp/roadsense-slurm) on free ports, so a system SLURM/munge on the same machine is neither used
# nor touched. `start` is idempotent: daemons of this dir already running are kept. The node advertises one
# GPU as a GRES whose device file is /dev/null, so the profile's GPU requests are scheduled
# here as on a real cluster; the stages still see no CUDA device and run on CPU. Partitions `cpu` (default)
# and `gpu` match workflow/profiles/slurm. No accounting (no slurmdbd): use `--slurm-status-command squeue`;
# MinJobAge is an hour so squeue still lists a run's finished jobs.
set -euo pipefail

DIR=$(realpath -m "${ROADSENSE_SLURM_DIR:-${TMPDIR:-/tmp}/roadsense-slurm}")   # absolute: it is matched in /proc/PID/cmdline
CONF=$DIR/slurm.conf
SOCKET=$DIR/munge/munge.socket
# Job steps need the config at the default path: the slurm-jobstep plugin drops every SLURM_* variable
# (SLURM_CONF too) before its `srun` inside a job. `start` links it there if that path is free and refuses
# if another SLURM's config is there; `stop` removes only its own link.
DEFAULT_CONF=/etc/slurm/slurm.conf
export SLURM_CONF=$CONF

log() { echo "local-slurm: $*" >&2; }

# pid of one of our daemons if it is running: the pid file's process must have our dir on its command line
# (a stale pid file whose pid was reused by another process is not ours)
ours() {
    local pidfile=$DIR/$1.pid pid
    [[ -s $pidfile ]] || return 1
    pid=$(<"$pidfile")
    [[ -r /proc/$pid/cmdline ]] && tr '\0' ' ' <"/proc/$pid/cmdline" | grep -qF -- "$DIR/" && echo "$pid"
}

install_packages() {
    command -v slurmctld >/dev/null && command -v slurmd >/dev/null && command -v munged >/dev/null \
        && command -v sbatch >/dev/null && return
    log "installing slurm-wlm and munge (apt)"
    apt-get update -q >&2
    DEBIAN_FRONTEND=noninteractive apt-get install -y -q slurm-wlm munge >&2
}

free_port() { python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'; }

write_config() {
    local node hw
    node=$(hostname -s)
    hw=$(slurmd -C | sed -n 's/^NodeName=[^ ]* //p')   # CPUs, sockets, cores, threads, RealMemory as found
    mkdir -p "$DIR"/{ctld,spool,log,munge}
    chmod 700 "$DIR/munge"
    [[ -s $DIR/munge/munge.key ]] || mungekey --create --keyfile="$DIR/munge/munge.key" --bits=1024
    cat >"$CONF" <<EOF
# written by workflow/scripts/local-slurm.sh
ClusterName=roadsense-local
SlurmctldHost=$node(127.0.0.1)
SlurmctldPort=$(free_port)
SlurmdPort=$(free_port)
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$SOCKET
StateSaveLocation=$DIR/ctld
SlurmdSpoolDir=$DIR/spool
SlurmctldPidFile=$DIR/slurmctld.pid
SlurmdPidFile=$DIR/slurmd.pid
SlurmctldLogFile=$DIR/log/slurmctld.log
SlurmdLogFile=$DIR/log/slurmd.log
PlugStackConfig=$DIR/plugstack.conf
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
MpiDefault=none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
MinJobAge=3600
ReturnToService=2
GresTypes=gpu
NodeName=$node NodeAddr=127.0.0.1 $hw Gres=gpu:1 State=UNKNOWN
PartitionName=cpu Nodes=$node Default=YES MaxTime=INFINITE State=UP
PartitionName=gpu Nodes=$node MaxTime=INFINITE State=UP
EOF
    # a gpu GRES needs a device file (with Count alone slurmd reports 0 and the node drains): /dev/null
    echo "NodeName=$node Name=gpu File=/dev/null" >"$DIR/gres.conf"
    : >"$DIR/plugstack.conf"
}

link_default_conf() {
    [[ -L $DEFAULT_CONF && $(readlink "$DEFAULT_CONF") == "$CONF" ]] && return
    if [[ -e $DEFAULT_CONF || -L $DEFAULT_CONF ]]; then
        log "$DEFAULT_CONF exists and is not this cluster's (another SLURM, or another local-slurm dir); not starting"
        exit 1
    fi
    mkdir -p "$(dirname "$DEFAULT_CONF")"
    ln -s "$CONF" "$DEFAULT_CONF"
}

start() {
    [[ $EUID -eq 0 ]] || { log "must run as root (slurmd starts the jobs as their user)"; exit 1; }
    install_packages
    link_default_conf
    if ! ours munged >/dev/null && ! ours slurmctld >/dev/null && ! ours slurmd >/dev/null; then
        write_config   # nothing of ours runs: fresh ports, so a port taken since the last start does not matter
    fi
    ours munged >/dev/null || munged --force --socket="$SOCKET" --key-file="$DIR/munge/munge.key" \
        --pid-file="$DIR/munged.pid" --log-file="$DIR/log/munged.log" --seed-file="$DIR/munge/munged.seed"
    ours slurmctld >/dev/null || slurmctld -f "$CONF"
    ours slurmd >/dev/null || slurmd -f "$CONF"
    local t
    for t in $(seq 120); do
        if [[ $(sinfo -h -N -o %T 2>/dev/null) == idle* || $(sinfo -h -N -o %T 2>/dev/null) == mix* ]]; then
            log "up (SLURM_CONF=$CONF)"
            return
        fi
        sleep 0.5
    done
    log "the node did not come up in 60 s; logs in $DIR/log:"
    tail -n 20 "$DIR"/log/*.log >&2 || true
    exit 1
}

stop() {
    local name pid t
    if ours slurmctld >/dev/null; then
        scancel --full --quiet --state=PENDING 2>/dev/null || true   # our cluster's jobs only (SLURM_CONF)
        scancel --full --quiet 2>/dev/null || true
        for t in $(seq 60); do
            [[ -z $(squeue -h -t RUNNING,COMPLETING,PENDING 2>/dev/null) ]] && break
            sleep 0.5
        done
    fi
    for name in slurmd slurmctld munged; do
        pid=$(ours "$name") || continue
        kill "$pid"
        for t in $(seq 40); do
            kill -0 "$pid" 2>/dev/null || break
            sleep 0.25
        done
        kill -0 "$pid" 2>/dev/null && kill -9 "$pid"
        rm -f "$DIR/$name.pid"
        log "stopped $name ($pid)"
    done
    if [[ -L $DEFAULT_CONF && $(readlink "$DEFAULT_CONF") == "$CONF" ]]; then rm -f "$DEFAULT_CONF"; fi
}

case "${1:-}" in
    start) start ;;
    stop) stop ;;
    env) echo "export SLURM_CONF=$CONF" ;;
    status) for n in munged slurmctld slurmd; do echo "$n: $(ours "$n" || echo stopped)"; done ;;
    *) echo "usage: $0 start|stop|env|status   (state in \$ROADSENSE_SLURM_DIR, default /tmp/roadsense-slurm)" >&2; exit 2 ;;
esac
