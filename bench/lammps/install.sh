#!/usr/bin/env bash
# Installs LAMMPS with the DPD-BASIC and OPENMP packages (the PyPI wheel, 22 Jul 2025 update 4,
# with its own MPICH) into a virtual environment; idempotent, about a minute.
# Debian's `lammps` package has no DPD-BASIC (no pair_style dpd/tstat) and cannot be used.
set -euo pipefail
LAMMPS_VENV=${LAMMPS_VENV:-$HOME/.local/lammps-venv}
if [ ! -x "$LAMMPS_VENV/bin/mpirun" ]; then
  python3 -m venv "$LAMMPS_VENV"
  "$LAMMPS_VENV/bin/pip" install --quiet "lammps[mpi]==2025.7.22.4.0"
fi
. "$(dirname "$0")/env.sh"
"$LMP_BIN" -h | sed -n 2,3p
