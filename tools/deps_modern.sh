#!/bin/sh
# A modern LAMMPS with the PLUGIN package, for fragment_styles_plugin.so
# (make test-modern): the PyPI `lammps` wheel and the MPICH it is built for
# (PyPI `mpich`, the wheel's [mpi] extra: libmpi.so.12 and mpi.h) in their
# own environment .venv-modern, apart from Debian's LAMMPS and OpenMPI.
# Quiet and idempotent; as root on Debian 12 it installs what the build
# needs (g++, cmake, python3-venv) with apt-get when that is missing.
#
# Debian's libmpich12 has the same MPICH ABI but names its library
# libmpich.so.12, not the libmpi.so.12 the wheel asks for; PyPI's mpich
# provides exactly that file, in .venv-modern/lib, with its headers.
set -eu
cd "$(dirname "$0")/.."

LAMMPS_WHEEL="lammps==2025.7.22.4.0"    # LAMMPS 22 Jul 2025, update 4
MPICH_WHEEL="mpich==5.0.2"

APT_PACKAGES="g++ make cmake python3 python3-venv"
missing=""
for pkg in $APT_PACKAGES; do
    dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed" \
        || missing="$missing $pkg"
done
if [ -n "$missing" ]; then
    echo "deps_modern: installing Debian packages:$missing"
    if [ "$(id -u)" -ne 0 ]; then SUDO=sudo; else SUDO=; fi
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq $missing >/dev/null
fi

VENV=.venv-modern
STAMP=$VENV/.installed
want="$LAMMPS_WHEEL $MPICH_WHEEL"
if [ ! -x $VENV/bin/lmp ] || [ "$(cat $STAMP 2>/dev/null)" != "$want" ]; then
    echo "deps_modern: installing $LAMMPS_WHEEL and $MPICH_WHEEL into $VENV"
    /usr/bin/python3 -m venv $VENV
    $VENV/bin/python -m pip install -q --upgrade pip
    $VENV/bin/python -m pip install -q "$LAMMPS_WHEEL" "$MPICH_WHEEL"
    echo "$want" > $STAMP
fi
