# Sourced by bench.sh and install.sh: where the LAMMPS wheel's binary and MPICH live.
export LAMMPS_VENV=${LAMMPS_VENV:-$HOME/.local/lammps-venv}
_site=$(ls -d "$LAMMPS_VENV"/lib/python3.*/site-packages 2>/dev/null | head -1)
export LMP_BIN=$_site/lammps/lmp          # the real executable (bin/lmp is a Python wrapper)
export LD_LIBRARY_PATH=$LAMMPS_VENV/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}
export MPIRUN=$LAMMPS_VENV/bin/mpirun     # the wheel's MPICH
