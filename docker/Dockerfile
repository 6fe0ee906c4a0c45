# femcell on Debian 12 (bookworm): the same set-up as `make setup`, then the tests.
#   docker build -f docker/Dockerfile -t femcell .
#   docker run --rm femcell                  # make test
#   docker run --rm -v "$PWD/out:/femcell/out" femcell make demo
FROM debian:bookworm

ENV DEBIAN_FRONTEND=noninteractive \
    OMPI_ALLOW_RUN_AS_ROOT=1 \
    OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 \
    OMP_NUM_THREADS=1 \
    OPENBLAS_NUM_THREADS=1

# The Makefile's APT_PACKAGES, plus make and git; the Makefile would install them itself, this
# layer only makes the image cache them.
RUN apt-get update \
 && apt-get install -y --no-install-recommends make git ca-certificates \
      python3-dolfinx python3-gmsh python3-meshio python3-petsc4py python3-mpi4py \
      python3-numpy python3-scipy python3-h5py python3-matplotlib python3-venv python3-pip \
      openmpi-bin libgl1 libxrender1 \
 && rm -rf /var/lib/apt/lists/*

WORKDIR /femcell
COPY . .
# venv from /usr/bin/python3 --system-site-packages, numpy pinned to Debian's, femcell editable
RUN make setup
CMD ["make", "test"]
