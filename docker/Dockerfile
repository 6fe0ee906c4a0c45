# femcell on Debian 12 (bookworm, dolfinx 0.5.2) or Debian 13 (trixie, dolfinx 0.9.0): the same
# set-up as `make setup`, then the tests.
#   docker build -f docker/Dockerfile -t femcell .                                # Debian 12
#   docker build -f docker/Dockerfile --build-arg DEBIAN_RELEASE=trixie -t femcell:13 .
#   docker run --rm femcell                  # make test
#   docker run --rm -v "$PWD/out:/femcell/out" femcell make demo
# `make test-debian12` / `make test-debian13` run these same steps (docker/dockerfile_steps.py
# reads them from this file) in a debootstrap root, without Docker.
ARG DEBIAN_RELEASE=bookworm
FROM debian:${DEBIAN_RELEASE}

ENV DEBIAN_FRONTEND=noninteractive \
    OMPI_ALLOW_RUN_AS_ROOT=1 \
    OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 \
    OMP_NUM_THREADS=1 \
    OPENBLAS_NUM_THREADS=1

WORKDIR /femcell
# The Debian packages first (the Makefile's APT_PACKAGES, its one list), in a layer of their own
# so that the image caches them.
COPY Makefile ./
RUN apt-get update \
 && apt-get install -y --no-install-recommends make ca-certificates \
 && make apt \
 && rm -rf /var/lib/apt/lists/*

COPY . .
# venv from /usr/bin/python3 --system-site-packages, numpy pinned to Debian's, femcell editable
RUN make setup
CMD ["make", "test"]
