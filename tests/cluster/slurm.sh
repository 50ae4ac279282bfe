#!/usr/bin/env bash
# marble sweep on a real Slurm: installs Debian's slurm-wlm and munge if they are missing,
# starts munged, slurmctld and slurmd on localhost (one node with this machine's cores), and
#  1. submits a small sweep with `marble sweep --backend slurm --submit`, waits for the job
#     array and the analysis job, and checks that every run's frames, snapshots and scene and
#     the analysis are byte-identical to the local runner's (`marble sweep` on this machine);
#  2. submits it again into a new directory, cancels the array half-way (scancel), shows
#     `marble sweep --status`, writes and submits the array again (only the unfinished runs) and
#     checks the same identity.
# Needs root (the daemons run as root). Stops every daemon it started.
# Usage: tests/cluster/slurm.sh [MARBLE_BINARY]   (default: the release build's)
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../.." && pwd)"
marble="${1:-${CARGO_TARGET_DIR:-$root/target}/release/marble}"
[ -x "$marble" ] || { echo "slurm.sh: $marble not found; build with cargo build --release --workspace" >&2; exit 2; }
[ "$(id -u)" = 0 ] || { echo "slurm.sh: must run as root (it starts slurmctld and slurmd)" >&2; exit 2; }

if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null; then
    echo "== installing slurm-wlm and munge"
    DEBIAN_FRONTEND=noninteractive apt-get install -y -q slurm-wlm munge >/dev/null 2>&1 || {
        apt-get update -q >/dev/null
        DEBIAN_FRONTEND=noninteractive apt-get install -y -q slurm-wlm munge >/dev/null
    }
fi

work="$(mktemp -d "${TMPDIR:-/tmp}/marble-slurm.XXXXXX")"
conf="$work/etc"
mkdir -p "$conf" "$work/state" "$work/spool" "$work/log" "$work/munge"
export SLURM_CONF="$conf/slurm.conf"
cpus=$(nproc)
mem=$(( $(awk '/MemTotal/ {print $2}' /proc/meminfo) / 1024 - 512 ))
cat > "$SLURM_CONF" <<EOF
ClusterName=marble-test
SlurmctldHost=localhost
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
StateSaveLocation=$work/state
SlurmdSpoolDir=$work/spool
SlurmctldPidFile=$work/slurmctld.pid
SlurmdPidFile=$work/slurmd.pid
SlurmctldLogFile=$work/log/slurmctld.log
SlurmdLogFile=$work/log/slurmd.log
SchedulerType=sched/backfill
KillWait=20
MpiDefault=none
NodeName=localhost CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=debug Nodes=localhost Default=YES MaxTime=INFINITE State=UP
EOF

# munged with its own key, socket and pid file, so that a munged already running is untouched.
munge_sock="$work/munge/munge.socket"
head -c 1024 /dev/urandom > "$work/munge/munge.key"
chmod 400 "$work/munge/munge.key"
pids=()
cleanup() {
    set +e
    scancel --user=root >/dev/null 2>&1
    for p in "${pids[@]}"; do kill "$p" 2>/dev/null; done
    for f in "$work/slurmctld.pid" "$work/slurmd.pid" "$work/munge/munged.pid"; do
        [ -f "$f" ] && kill "$(cat "$f")" 2>/dev/null
    done
    sleep 1
    rm -rf "$work"
}
trap cleanup EXIT
munged --key-file="$work/munge/munge.key" --socket="$munge_sock" \
    --pid-file="$work/munge/munged.pid" --log-file="$work/log/munged.log" \
    --seed-file="$work/munge/munged.seed" -f
# Slurm's auth/munge plugin finds the socket through this option.
echo "AuthInfo=socket=$munge_sock" >> "$SLURM_CONF"
slurmctld -c -f "$SLURM_CONF"
slurmd -c -f "$SLURM_CONF"
for _ in $(seq 60); do
    state=$(sinfo -h -N -o %T 2>/dev/null || true)
    [ "$state" = idle ] && break
    sleep 1
done
[ "$state" = idle ] || { echo "slurm.sh: the node did not come up (state '$state')" >&2; tail -n 20 "$work"/log/*.log >&2; exit 1; }
echo "== slurm up: $(sinfo -h -o '%P %D nodes %c cpus %T')"

# A small study: 4 runs with a colloid in a box of 11 σ.
grid=(--grid run.seed=1,2,3,4 --set box.length=11 --set run.equilibration=100
      --set run.steps=1500 --set output.every=10 --set output.snapshot_every=500
      --set output.checkpoint_every=100)

# Waits until no job of ours is pending or running.
wait_jobs() {
    for _ in $(seq 900); do
        [ -z "$(squeue -h -o %i)" ] && return 0
        sleep 1
    done
    echo "slurm.sh: jobs still queued after 15 min" >&2
    squeue >&2
    return 1
}

source "$here/compare.sh"

echo "== the local runner"
"$marble" sweep "${grid[@]}" --out "$work/local" --quiet >/dev/null

echo "== case 1: the sweep as one job array and the analysis after it"
"$marble" sweep "${grid[@]}" --out "$work/slurm" --backend slurm --cpus-per-task 1 --submit
wait_jobs
sacct_state=$(cat "$work"/slurm/slurm/analyze-*.log | tail -n 1)
echo "analysis job log: $sacct_state"
"$marble" sweep --status "$work/slurm"
compare "$work/local" "$work/slurm"

echo "== case 2: cancel the array half-way, then submit again"
"$marble" sweep "${grid[@]}" --out "$work/cancel" --backend slurm --cpus-per-task 1 --submit
# Cancel once a run has written frames beyond its first checkpoints.
for _ in $(seq 300); do
    n=$(find "$work/cancel/runs" -name checkpoint.bin | wc -l)
    [ "$n" -ge 1 ] && break
    sleep 0.5
done
sleep 2
scancel --user=root
wait_jobs
echo "-- after scancel:"
"$marble" sweep --status "$work/cancel"
"$marble" sweep "${grid[@]}" --out "$work/cancel" --backend slurm --cpus-per-task 1 --submit
echo "-- the array again holds $(wc -l < "$work/cancel/slurm/runs.txt") runs"
wait_jobs
"$marble" sweep --status "$work/cancel"
compare "$work/local" "$work/cancel"
echo "== slurm: ok"
