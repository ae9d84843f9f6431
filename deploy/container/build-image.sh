#!/usr/bin/env bash
# Build the `myolink:latest` image without any image registry: a Debian base made here by
# debootstrap from the host's own Debian mirror, then the project's wheel and its dependencies'
# wheels (built on this host) installed into a venv. The image build itself needs no network.
#
#   deploy/container/build-image.sh          # from the repository root (make image)
#
# Needs Debian's podman, runc and debootstrap (apt install podman runc debootstrap) and root.
# Podman reads build/containers.conf (made here): runc as the runtime (this kernel's hybrid
# cgroups are refused by crun) and ulimits at or below the host's hard limits (runc may not exceed them).
set -euo pipefail
cd "$(dirname "$0")/../.."
PYTHON=${PYTHON:-python3}
mkdir -p build
export CONTAINERS_CONF="$PWD/build/containers.conf"
# nproc: runc is refused (EPERM) above 4096 here even as root, below the shell's hard limit
NPROC_MAX=$(ulimit -Hu); [ "$NPROC_MAX" = unlimited ] || [ "$NPROC_MAX" -gt 4096 ] && NPROC_MAX=4096
NOFILE="nofile=$(ulimit -Hn):$(ulimit -Hn)" NPROC="nproc=$NPROC_MAX:$NPROC_MAX"
cat > "$CONTAINERS_CONF" <<CONF
[containers]
default_ulimits = ["$NOFILE", "$NPROC"]
[engine]
runtime = "runc"
CONF

SUITE=$(. /etc/os-release && echo "$VERSION_CODENAME")
BASE="localhost/myolink-base:$SUITE"
if ! podman image exists "$BASE"; then
    # the mirror this host's apt already uses (no address of our own in the repository)
    MIRROR=${DEBIAN_MIRROR:-$(awk '/^URIs:/ {print $2; exit}' /etc/apt/sources.list.d/*.sources 2>/dev/null \
        || awk '/^deb / {print $2; exit}' /etc/apt/sources.list)}
    ROOT=$(mktemp -d)
    trap 'rm -rf "$ROOT"' EXIT
    echo "debootstrap $SUITE (minbase + python3) ..." >&2
    debootstrap --variant=minbase --include=python3,python3-venv,ca-certificates,openssl \
        "$SUITE" "$ROOT" "$MIRROR" > build/debootstrap.log
    rm -rf "$ROOT"/var/cache/apt/archives/*.deb "$ROOT"/var/lib/apt/lists/*
    tar -C "$ROOT" -c . | podman import --change 'CMD ["/bin/bash"]' - "$BASE" > /dev/null
fi

echo "wheels for the image ..." >&2
rm -rf build/wheelhouse
"$PYTHON" -m pip wheel --quiet --wheel-dir build/wheelhouse .

podman build --network=none --ulimit "$NOFILE" --ulimit "$NPROC" --build-arg BASE="$BASE" -f deploy/Dockerfile -t myolink:latest .
