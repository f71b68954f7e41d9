#!/bin/sh
# A local stand-in for the Dockerfile's base image, where no image registry is
# reachable: Debian bookworm (Python 3.11, as python:3.11-slim is) from a Debian
# mirror by debootstrap, with `python` and `pip` first on PATH from a virtual
# environment (/usr/local/python/bin; Debian's own Python refuses pip installs outside
# one, PEP 668; a symlink to the venv's python would not find its pyvenv.cfg).
#
#   sudo deploy/base-image.sh [TAG]     # TAG defaults to python:3.11-slim
#
# It is tagged with the official image's name, so the Dockerfile builds unchanged; or
# give another TAG and build with `--build-arg BASE_IMAGE=TAG`.  Needs root, docker and
# debootstrap (apt-get install -y debootstrap docker.io).  A real python:3.11-slim
# differs in details (CPython built from source in /usr/local, pip newer): the image is
# a stand-in for testing the recipe, not the one to ship.
#
# EXTRA_CA_DIR=DIR adds the certificates DIR/*.crt to the image's trust store (and
# points pip at it), for a network whose HTTPS goes through a proxy with its own
# certificate authority (this machine's: /usr/local/share/ca-certificates).
set -eu
TAG=${1:-python:3.11-slim}
MIRROR=${DEBIAN_MIRROR:-http://deb.debian.org/debian}
ROOT=$(mktemp -d /var/tmp/auvplan-base.XXXXXX)
trap 'rm -rf "$ROOT"' EXIT

debootstrap --variant=minbase --include=python3,python3-venv,ca-certificates \
    bookworm "$ROOT" "$MIRROR"
if [ -n "${EXTRA_CA_DIR:-}" ]; then
    cp "$EXTRA_CA_DIR"/*.crt "$ROOT/usr/local/share/ca-certificates/"
    chroot "$ROOT" update-ca-certificates
fi
chroot "$ROOT" python3 -m venv /usr/local/python
chroot "$ROOT" sh -c 'apt-get clean && rm -rf /var/lib/apt/lists/* /var/cache/apt/*.bin'
tar -C "$ROOT" -c . | docker import \
    --change 'ENV PATH=/usr/local/python/bin:/usr/local/bin:/usr/local/sbin:/usr/sbin:/usr/bin:/sbin:/bin' \
    --change 'ENV LANG=C.UTF-8' \
    --change 'ENV PIP_CERT=/etc/ssl/certs/ca-certificates.crt' \
    --change 'CMD ["python3"]' \
    - "$TAG"
docker run --rm "$TAG" python -c "import sys; print('stand-in', sys.version)"
