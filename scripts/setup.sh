#!/usr/bin/env bash
# One-time set-up on a fresh machine: the HDF5 C library (via apt-get where we can),
# the Python packages of scripts/requirements.txt, the vesica Python package (python/)
# and a release build of vesica.
set -euo pipefail
cd "$(dirname "$0")/.."

if ! pkg-config --exists hdf5 2>/dev/null; then
  if command -v apt-get >/dev/null 2>&1 && [ "$(id -u)" = 0 ]; then
    echo "setup: installing the HDF5 C library (libhdf5-dev) with apt-get"
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libhdf5-dev pkg-config hdf5-tools >/dev/null
  elif command -v apt-get >/dev/null 2>&1 && command -v sudo >/dev/null 2>&1; then
    echo "setup: installing the HDF5 C library (libhdf5-dev) with sudo apt-get"
    sudo apt-get update -qq
    sudo DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libhdf5-dev pkg-config hdf5-tools >/dev/null
  else
    echo "setup: vesica needs the HDF5 C library (>= 1.10) and pkg-config." >&2
    echo "  Debian/Ubuntu: apt-get install libhdf5-dev pkg-config" >&2
    echo "  Fedora: dnf install hdf5-devel pkgconf;  macOS: brew install hdf5 pkg-config" >&2
    exit 1
  fi
fi

# A real single-node SLURM (slurm-wlm, munge) for the test of scripts/slurm_sweep.sh in
# tests/cli/slurm.rs, which starts its own slurmctld, slurmd and munged on localhost; as
# root only (slurmd needs it): elsewhere that test prints SKIPPED.
if ! { [ -x /usr/sbin/slurmctld ] || command -v slurmctld >/dev/null 2>&1; } \
   || ! { [ -x /usr/sbin/munged ] || command -v munged >/dev/null 2>&1; }; then
  if command -v apt-get >/dev/null 2>&1 && [ "$(id -u)" = 0 ]; then
    echo "setup: installing slurm-wlm and munge with apt-get (the real-SLURM test)"
    slurm_install() { DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends slurm-wlm munge >/dev/null; }
    slurm_install || { apt-get update -qq && slurm_install; } \
      || echo "setup: could not install slurm-wlm and munge: the real-SLURM test will be skipped" >&2
  else
    echo "setup: no slurm-wlm/munge (needs root and apt-get): the real-SLURM test will be skipped" >&2
  fi
fi

# pip as the user's pip would run it; on a Debian-managed Python (PEP 668) the second try
# passes --break-system-packages.
pip_install() {
  python3 -m pip install -q "$@" 2>/dev/null || python3 -m pip install -q --break-system-packages "$@"
}

if ! python3 -c "import h5py, numpy, matplotlib, pandas, nbclient, nbformat, ipykernel, meshio, wheel, ase, MDAnalysis, gsd" >/dev/null 2>&1; then
  echo "setup: installing the Python packages of scripts/requirements.txt"
  pip_install -r scripts/requirements.txt \
    || { [ "$(id -u)" = 0 ] && apt-get install -y -qq python3-h5py python3-numpy python3-matplotlib \
           python3-pandas python3-nbclient python3-nbformat python3-ipykernel python3-wheel >/dev/null; }
  python3 -c "import h5py, numpy, matplotlib, pandas" \
    || { echo "setup: could not install h5py, numpy, matplotlib, pandas" >&2; exit 1; }
fi

# setuptools >= 77 (python/pyproject.toml's SPDX license; the wheel test builds without
# build isolation, with this setuptools).
if ! python3 -c "import setuptools, sys; sys.exit(int(setuptools.__version__.split('.')[0]) < 77)" >/dev/null 2>&1; then
  echo "setup: installing setuptools >= 77"
  pip_install "setuptools>=77" || echo "setup: could not install setuptools >= 77" >&2
fi

# The vesica Python package of this checkout (python/), installed editable: `import vesica`
# from anywhere (scripts/, notebooks) reads python/vesica as it is here, so the scripts
# always match the binary built beside them. Skipped when it is already so installed.
if ! python3 -c 'import os, sys, vesica; sys.exit(os.path.realpath(os.path.dirname(vesica.__file__)) != os.path.realpath("python/vesica"))' >/dev/null 2>&1; then
  echo "setup: installing the vesica Python package of this checkout (pip install -e ./python)"
  pip_install --no-deps -e ./python || { echo "setup: pip install -e ./python failed" >&2; exit 1; }
fi

cargo build --release
echo "setup: done (binary: target/release/vesica)"
