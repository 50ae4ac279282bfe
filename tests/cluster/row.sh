#!/usr/bin/env bash
# marble sweep through row (glotzerlab's workflow tool) in its local mode: installs row with
# cargo if it is missing, writes a small sweep with `marble sweep --backend row`, and
#  1. runs it with `row submit` until every action is complete, and checks that every run's
#     frames, snapshots and scene and the analysis are byte-identical to the local runner's;
#  2. does it again into a new directory, stops the job half-way through the second run
#     (SIGTERM: it checkpoints and exits; the first run is finished, so row finds the analysis
#     eligible for one directory of three), submits again, and checks the same identity.
# Usage: tests/cluster/row.sh [MARBLE_BINARY]   (default: the release build's)
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../.." && pwd)"
marble="${1:-${CARGO_TARGET_DIR:-$root/target}/release/marble}"
[ -x "$marble" ] || { echo "row.sh: $marble not found; build with cargo build --release --workspace" >&2; exit 2; }
export PATH="$HOME/.cargo/bin:$PATH"
if ! command -v row >/dev/null; then
    echo "== installing row (cargo install row)"
    cargo install row --locked --quiet
fi
echo "== $(row --version)"
work="$(mktemp -d "${TMPDIR:-/tmp}/marble-row.XXXXXX")"
trap 'rm -rf "$work"' EXIT
source "$here/compare.sh"

grid=(--grid run.seed=1,2,3 --set box.length=11 --set run.equilibration=100
      --set run.steps=1500 --set output.every=10 --set output.snapshot_every=500
      --set output.checkpoint_every=100)

echo "== the local runner"
"$marble" sweep "${grid[@]}" --out "$work/local" --quiet >/dev/null 2>&1

# row submit (local mode: the cluster `none` runs the jobs here, one after another) until
# both actions are complete in every directory.
submit_all() {
    for i in 1 2 3; do
        (cd "$1" && row submit --cluster none --yes >"$1/submit-$i.log" 2>&1) || true
        if (cd "$1" && row show status --cluster none 2>/dev/null) | awk 'NR > 1 && ($3 + $4 + $5 > 0) {bad = 1} END {exit bad}'; then
            return 0
        fi
    done
    (cd "$1" && row show status --cluster none)
    grep -v " steps (" "$1"/submit-*.log >&2 || true
    echo "row.sh: actions left after three submissions" >&2
    return 1
}

echo "== case 1: row submit"
"$marble" sweep "${grid[@]}" --out "$work/row" --backend row --cpus-per-task 1
submit_all "$work/row"
(cd "$work/row" && row show status --cluster none)
compare "$work/local" "$work/row"

echo "== case 2: a run stopped half-way (SIGTERM), then row submit again"
"$marble" sweep "${grid[@]}" --out "$work/stop" --backend row --cpus-per-task 1
(cd "$work/stop" && row submit --cluster none --yes -n 1 >/dev/null 2>&1) &
submitter=$!
for _ in $(seq 600); do
    [ -e "$work/stop/runs/run.seed=2/checkpoint.bin" ] && break
    sleep 0.1
done
pkill -TERM -f "simulate --resume runs/" || true
wait "$submitter" || true
echo "-- after SIGTERM:"
"$marble" sweep --status "$work/stop" | tee "$work/status.txt"
grep -q "1 done, 1 running or partial, 1 not started" "$work/status.txt" ||
    { echo "row.sh: the SIGTERM did not stop the job in its second run" >&2; exit 1; }
submit_all "$work/stop"
(cd "$work/stop" && row show status --cluster none)
compare "$work/local" "$work/stop"
echo "== row: ok"
