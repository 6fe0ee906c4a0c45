# femcell set-up and the two README commands: `make demo` and `make test` (and `make docs`).
# Both install whatever is missing (Debian packages, the venv, femcell in editable mode) and are
# safe to run again: each step checks before it acts.

SHELL := /bin/bash
SYSTEM_PYTHON := /usr/bin/python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.femcell-installed
# FEniCSx and its binary companions come from Debian: they import only in the system interpreter
# or in a venv made from it with --system-site-packages.
# Tested on Debian 12 (dolfinx 0.5.2) and Debian 13 (dolfinx 0.9.0): `make test-debian12`,
# `make test-debian13`. libgl1, libegl1 and libxrender1 are what the VTK wheel (pyvista) loads
# for off-screen rendering; a minimal root lacks them and Plotter.screenshot crashes there.
# libopenblas0-pthread replaces the reference BLAS/LAPACK (numpy, scipy and PETSc load it through
# the libblas.so.3/liblapack.so.3 alternatives; see the blas target); python3-threadpoolctl lets a
# run record which BLAS it used (summary.json) and keep one BLAS thread per MPI rank.
# python3-hypothesis is for the property-based tests (tests/test_properties.py);
# python3-pytest-xdist runs the suite on every core (PYTEST_XDIST below).
APT_PACKAGES := python3-dolfinx python3-gmsh python3-meshio python3-petsc4py python3-mpi4py \
	python3-numpy python3-scipy python3-h5py python3-matplotlib python3-venv python3-pip python3-tqdm \
	openmpi-bin libopenblas0-pthread python3-threadpoolctl python3-hypothesis python3-pytest-xdist \
	libgl1 libegl1 libxrender1 \
	python3-sphinx python3-myst-parser furo libjs-mathjax
# python3-sphinx, python3-myst-parser, furo (the theme) and libjs-mathjax build the book
# (`make docs`; `make test` builds it once, tests/test_docs.py): all from Debian, no pip.
# MPI as root (containers, CI) needs this; harmless otherwise.
export OMPI_ALLOW_RUN_AS_ROOT := 1
export OMPI_ALLOW_RUN_AS_ROOT_CONFIRM := 1
export OMPI_MCA_rmaps_base_oversubscribe := 1
# One BLAS thread per MPI rank; the solver parallelises with MPI.
export OMP_NUM_THREADS ?= 1
export OPENBLAS_NUM_THREADS ?= 1

.PHONY: setup apt blas demo test test-slow test-mpi bench lint clean test-debian12 \
	test-debian13 clean-roots check-paraview gallery docs check-docs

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
	@$(MAKE) --no-print-directory blas

# Installing libopenblas0-pthread makes it the automatic choice (it outranks the reference
# libblas3/liblapack3); an alternative set by hand to something else is reported, not overridden.
blas:
	@update-alternatives --get-selections | awk '/^lib(blas|lapack)\.so\.3-/ { n++; \
	  if ($$3 ~ /openblas/) print "BLAS/LAPACK: " $$1 " -> " $$3; \
	  else { bad = 1; print "BLAS/LAPACK: " $$1 " -> " $$3 " is not OpenBLAS; fix with: " \
	    "update-alternatives --auto " $$1 > "/dev/stderr" } } \
	  END { if (n < 2) { print "no libblas.so.3/liblapack.so.3 alternatives" > "/dev/stderr"; bad = 1 } \
	    exit bad }'

# The constraints file pins every binary module Debian provides to the system's version, so pip
# never pulls numpy 2 (or a scipy/h5py/matplotlib built against it) into the venv.
$(STAMP): pyproject.toml Makefile | apt
	@test -x $(PY) || $(SYSTEM_PYTHON) -m venv --system-site-packages $(VENV)
	@$(SYSTEM_PYTHON) -c "import importlib, importlib.metadata as md; \
	  mods = dict(numpy='numpy', scipy='scipy', h5py='h5py', matplotlib='matplotlib', pillow='PIL'); \
	  dists = md.packages_distributions(); \
	  dist = lambda d, m: md.version(d) if d in [x.lower() for x in dists.get(m, [])] \
	    else importlib.import_module(m).__version__; \
	  print('\n'.join(f'{d}=={dist(d, m)}' for d, m in mods.items()))" > $(VENV)/constraints.txt
	$(PY) -m pip install -q -c $(VENV)/constraints.txt -e ".[dev]"
	@$(PY) -c "import dolfinx, pyvista, numpy; print('femcell environment: dolfinx', dolfinx.__version__, 'numpy', numpy.__version__, 'pyvista', pyvista.__version__)"
	@touch $(STAMP)

# --overwrite: a second `make demo` replaces the first demo run (out/demo holds nothing else).
demo: setup
	$(PY) -m femcell run single-phase --out out/demo --plots --overwrite

# PYTEST_ARGS: extra pytest arguments (e.g. -k or --deselect), also passed into the roots below.
# PYTEST_XDIST: the suite's tests are independent processes' worth of work each (one BLAS thread,
# own tmp dirs, atomic mesh cache), so pytest-xdist spreads them over the cores: 805 s instead
# of 1650 s on 2 cores. `make test PYTEST_XDIST=` runs them one after another.
PYTEST_XDIST ?= -n auto
test: setup
	$(PY) -m pytest $(PYTEST_XDIST) $(PYTEST_ARGS)

test-slow: setup
	$(PY) -m pytest -m slow

# The parallel suite alone (the default suite also runs it, through tests/test_mpi.py)
test-mpi: setup
	mpirun -n 2 $(PY) -m pytest tests/mpi -q -p no:cacheprovider

bench: setup
	$(PY) benchmarks/bench_slab.py

lint: setup
	$(PY) -m ruff check femcell tests demos benchmarks tools docs
	$(PY) -m ruff format --check femcell tests demos benchmarks tools docs

# Not in CI: opens out/demo in ParaView (Debian's paraview; pvbatch, ParaView's Python, under a
# virtual X server), warps the slab by its displacement, colours it by |u| and writes a PNG.
PARAVIEW_PACKAGES := paraview python3-paraview xvfb xauth
check-paraview: setup
	@missing=""; for p in $(PARAVIEW_PACKAGES); do \
	  dpkg-query -W -f='$${Status}' $$p 2>/dev/null | grep -q "install ok installed" || missing="$$missing $$p"; \
	done; \
	if [ -n "$$missing" ]; then \
	  SUDO=""; [ "$$(id -u)" -ne 0 ] && SUDO=sudo; \
	  $$SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq --no-install-recommends $$missing; \
	fi
	@test -f out/demo/fields_final.vtu || $(PY) -m femcell run single-phase --out out/demo --quiet
	xvfb-run -a -n 47 -s "-screen 0 1920x1080x24" pvbatch tools/paraview_check.py out/demo out/demo/paraview_warp.png

# The book's gallery pictures: every figure demo with --fast, a small copy in docs/gallery/
# (GALLERY_ARGS: demo names and/or --reuse, e.g. `make gallery GALLERY_ARGS="fig10_travelling_wave"`).
gallery: setup
	$(PY) tools/gallery.py $(GALLERY_ARGS)

# The book: docs/_build/html, warnings are errors (-W --keep-going), its build time printed.
# Built by the system interpreter: Sphinx, MyST and their markdown-it come from Debian as one
# set (the venv holds a newer markdown-it that pyvista's CLI pulls in); docs/conf.py puts the
# source tree first on sys.path, so the API reference imports this femcell (lazily; no solver
# runs). DOCS_ARGS: more sphinx-build options (e.g. -E to rebuild every page).
DOCS_BUILD := docs/_build
docs: setup
	@start=$$EPOCHREALTIME; \
	$(SYSTEM_PYTHON) -m sphinx -W --keep-going -b html -q -d $(DOCS_BUILD)/doctrees $(DOCS_ARGS) docs $(DOCS_BUILD)/html \
	  && awk -v s="$$start" -v e="$$EPOCHREALTIME" -v d="$(DOCS_BUILD)" \
	    'BEGIN { printf "docs: %s/html/index.html built in %.1f s\n", d, e - s }'

# The built index and one gallery page in headless Chromium (Debian's chromium, installed if
# missing); screenshots in docs/_build/screenshots/.
CHROMIUM_PACKAGES := chromium
check-docs: docs
	@missing=""; for p in $(CHROMIUM_PACKAGES); do \
	  dpkg-query -W -f='$${Status}' $$p 2>/dev/null | grep -q "install ok installed" || missing="$$missing $$p"; \
	done; \
	if [ -n "$$missing" ]; then \
	  SUDO=""; [ "$$(id -u)" -ne 0 ] && SUDO=sudo; \
	  $$SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq --no-install-recommends $$missing; \
	fi
	$(PY) tools/check_docs.py $(DOCS_BUILD)/html $(DOCS_BUILD)/screenshots

clean:
	rm -rf out .pytest_cache docs/_build

# The Dockerfile's steps, the test suite and `make demo` on a fresh clone of HEAD inside a minimal
# root of that release, built once with debootstrap (cached in .roots/; `make clean-roots`).
# Needs root, network to Debian's archive and PyPI, and many minutes (not part of .ci/run).
ROOTS := .roots
test-debian12:
	@mkdir -p $(ROOTS)
	set -o pipefail; bash docker/debian-root.sh test bookworm $(ROOTS)/debian12 2>&1 \
	  | tee $(ROOTS)/test-debian12.log

test-debian13:
	@mkdir -p $(ROOTS)
	set -o pipefail; bash docker/debian-root.sh test trixie $(ROOTS)/debian13 2>&1 \
	  | tee $(ROOTS)/test-debian13.log

clean-roots:
	@if grep -qF " $(abspath $(ROOTS))/" /proc/mounts; then \
	  echo "something is still mounted under $(ROOTS)/; not removing it" >&2; exit 1; fi
	rm -rf $(ROOTS)
