#!/usr/bin/env bash
# Throughput of LAMMPS pair_style dpd/tstat on marble's solvent (rho = 3, gamma = 5, r_c = 1,
# kT = 1, m = 1, dt = 0.01, fix nve), the comparison `marble bench --vs-lammps` runs.
# usage: bench.sh L NCORES [MODE] [SKIN] [NWARM] [NRUN]
#   L       box side; 3 L^3 beads (L = 20: 24 000, L = 40: 192 000)
#   NCORES  1 or 2
#   MODE    plain   one MPI rank, plain styles (NCORES = 1)
#           omp     one rank with NCORES OpenMP threads (-sf omp)
#           mpi     NCORES MPI ranks, plain styles
#           mpiomp  NCORES MPI ranks of one thread each (-sf omp)
#           auto    (default) the fastest on a 2-core machine: omp for 1 core, mpiomp for 2
#   SKIN    neighbour skin (default 0.4, the fastest measured for this fluid)
#   NWARM   untimed warm-up steps (default 500); NRUN timed steps (default 2000)
# Prints LAMMPS' loop time of the timed run; the LAST LINE is particle-steps per second.
# Install LAMMPS first with install.sh beside this file.
set -euo pipefail
HERE=$(cd "$(dirname "$0")" && pwd)
. "$HERE/env.sh"
L=${1:?usage: bench.sh L NCORES [MODE] [SKIN] [NWARM] [NRUN]}
NC=${2:-1}; MODE=${3:-auto}; SKIN=${4:-0.4}; NWARM=${5:-500}; NRUN=${6:-2000}
[ -x "$LMP_BIN" ] || { echo "bench.sh: no LAMMPS at $LMP_BIN; run $HERE/install.sh first" >&2; exit 2; }
if [ "$MODE" = auto ]; then if [ "$NC" = 1 ]; then MODE=omp; else MODE=mpiomp; fi; fi
export OMP_NUM_THREADS=1
LOG=$(mktemp "${TMPDIR:-/tmp}/marble-lammps.XXXXXX.log")
trap 'rm -f "$LOG"' EXIT
ARGS=(-in "$HERE/in.bench" -var L "$L" -var skin "$SKIN" -var nwarm "$NWARM" -var nrun "$NRUN"
      -log "$LOG" -screen none -nocite)
case $MODE in
  plain)  [ "$NC" = 1 ] || { echo "bench.sh: MODE plain needs NCORES = 1" >&2; exit 2; }
          "$LMP_BIN" "${ARGS[@]}" ;;
  omp)    OMP_NUM_THREADS=$NC "$LMP_BIN" -sf omp -pk omp "$NC" "${ARGS[@]}" ;;
  mpi)    "$MPIRUN" -np "$NC" "$LMP_BIN" "${ARGS[@]}" ;;
  mpiomp) "$MPIRUN" -np "$NC" "$LMP_BIN" -sf omp -pk omp 1 "${ARGS[@]}" ;;
  *) echo "bench.sh: unknown MODE $MODE (plain, omp, mpi, mpiomp, auto)" >&2; exit 2 ;;
esac
grep -E "^Loop time|^Neighbor list builds|CPU use" "$LOG" | tail -3
awk -v mode="$MODE" -v nc="$NC" -v skin="$SKIN" '/^Loop time of/{t=$4; n=$9; m=$12}
  END{printf "mode=%s ncores=%s skin=%s atoms=%d steps=%d loop_s=%.4f ms_per_step=%.4f\n", mode, nc, skin, m, n, t, 1000*t/n;
      printf "%.6e\n", n*m/t}' "$LOG"
