#!/usr/bin/env bash
# Installs every Debian 12 package this project needs to build, test and plot.
# Idempotent and non-interactive; run as root (or through sudo).
set -euo pipefail

packages=(
  build-essential cmake pkg-config git procps  # procps: pgrep, used by the coupler tests
  libeigen3-dev
  libzmq3-dev cppzmq-dev
  libmsgpack-cxx-dev
  libhdf5-dev
  libsuitesparse-dev libopenblas0-pthread
  catch2
  libtomlplusplus-dev
  libcli11-dev
  libcgal-dev
  python3-numpy python3-matplotlib python3-h5py
  python3-zmq python3-msgpack                   # the Python participant (tests/coupler/point_masses_participant.py)
  clang libclang-rt-14-dev  # libFuzzer and the sanitizer runtimes (scripts/fuzz_protocol.sh)
  gmsh                                          # the Gmsh mesh tests (tests/sem_solver/test_gmsh_run.cpp)
  libopenmpi-dev openmpi-bin libmetis-dev       # MPI-parallel solvers (COSIM_MPI), their mpirun tests, METIS
)

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ "${#missing[@]}" -eq 0 ]; then
  echo "install_deps: all ${#packages[@]} packages already installed"
  exit 0
fi

SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
echo "install_deps: installing ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
