# femcell set-up and the two README commands: `make demo` and `make test`.
# Both install whatever is missing (Debian packages, the venv, femcell in editable mode) and are
# safe to run again: each step checks before it acts.

SHELL := /bin/bash
SYSTEM_PYTHON := /usr/bin/python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.femcell-installed
# FEniCSx and its binary companions come from Debian: they import only in the system interpreter
# or in a venv made from it with --system-site-packages.
APT_PACKAGES := python3-dolfinx python3-gmsh python3-meshio python3-petsc4py python3-mpi4py \
	python3-numpy python3-scipy python3-h5py python3-matplotlib python3-venv python3-pip \
	openmpi-bin libgl1 libxrender1
# MPI as root (containers, CI) needs this; harmless otherwise.
export OMPI_ALLOW_RUN_AS_ROOT := 1
export OMPI_ALLOW_RUN_AS_ROOT_CONFIRM := 1
export OMPI_MCA_rmaps_base_oversubscribe := 1
# One BLAS thread per MPI rank; the solver parallelises with MPI.
export OMP_NUM_THREADS ?= 1
export OPENBLAS_NUM_THREADS ?= 1

.PHONY: setup apt demo test test-slow test-mpi bench lint clean

setup: $(STAMP)

apt:
	@missing=""; for p in $(APT_PACKAGES); do \
	  dpkg-query -W -f='$${Status}' $$p 2>/dev/null | grep -q "install ok installed" || missing="$$missing $$p"; \
	done; \
	if [ -n "$$missing" ]; then \
	  echo "installing Debian packages:$$missing"; \
	  SUDO=""; [ "$$(id -u)" -ne 0 ] && SUDO=sudo; \
	  $$SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq --no-install-recommends $$missing; \
	fi

# The constraints file pins every binary module Debian provides to the system's version, so pip
# never pulls numpy 2 (or a scipy/h5py/matplotlib built against it) into the venv.
$(STAMP): pyproject.toml Makefile | apt
	@test -x $(PY) || $(SYSTEM_PYTHON) -m venv --system-site-packages $(VENV)
	@$(SYSTEM_PYTHON) -c "import numpy, scipy, h5py, matplotlib, PIL; \
	  print('\n'.join(f'{m.__name__}=={m.__version__}' for m in (numpy, scipy, h5py, matplotlib))); \
	  print(f'pillow=={PIL.__version__}')" > $(VENV)/constraints.txt
	$(PY) -m pip install -q -c $(VENV)/constraints.txt -e ".[dev]"
	@$(PY) -c "import dolfinx, pyvista, numpy; print('femcell environment: dolfinx', dolfinx.__version__, 'numpy', numpy.__version__, 'pyvista', pyvista.__version__)"
	@touch $(STAMP)

demo: setup
	$(PY) -m femcell run single-phase --out out/demo --plots

test: setup
	$(PY) -m pytest

test-slow: setup
	$(PY) -m pytest -m slow

bench: setup
	$(PY) benchmarks/bench_slab.py

lint: setup
	$(PY) -m ruff check femcell tests demos benchmarks
	$(PY) -m ruff format --check femcell tests demos benchmarks

clean:
	rm -rf out .pytest_cache
