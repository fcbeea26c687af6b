#!/bin/sh
# Install what the project needs when it is missing; quiet and idempotent.
# System packages come from Debian (apt-get), Python packages go into .venv.
# deps.sh system | python: only one of the two (make builds the styles
# while the Python environment installs).
set -eu
cd "$(dirname "$0")/.."
part=${1:-all}
case $part in all|system|python) ;; *) echo "usage: $0 [system|python]" >&2; exit 2 ;; esac

APT_PACKAGES="lammps liblammps-dev python3-lammps openmpi-bin libopenmpi-dev \
libfmt-dev g++ make cmake python3 python3-venv python3-dev"

if [ "$part" != python ]; then
missing=""
for pkg in $APT_PACKAGES; do
    dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed" \
        || missing="$missing $pkg"
done
if [ -n "$missing" ]; then
    echo "deps: installing Debian packages:$missing"
    if [ "$(id -u)" -ne 0 ]; then SUDO=sudo; else SUDO=; fi
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq $missing >/dev/null
fi
fi
[ "$part" != system ] || exit 0

# The venv uses Debian's python3, the interpreter python3-lammps is built for.
VENV=.venv
STAMP=$VENV/.requirements.sha
UV_VERSION=0.13.15
want=$(cat requirements.txt pyproject.toml | sha256sum | cut -d' ' -f1)
if [ ! -x $VENV/bin/python ] || [ "$(cat $STAMP 2>/dev/null)" != "$want" ]; then
    echo "deps: creating Python environment in $VENV"
    /usr/bin/python3 -m venv $VENV
    # uv installs the pinned wheels and compiles their bytecode in 11 s where
    # pip takes 45 s (it compiles one file at a time). Compiled here, not on
    # first import: with PYTHONDONTWRITEBYTECODE set (as on the CI machine)
    # every process would compile pandas and matplotlib again, and the
    # suite took 50 % longer. uv is given pip's index, extra index and
    # find-links (from the environment or pip's configuration) and the
    # system's certificates (or pip's). Without uv (no wheel for this
    # platform, an index uv cannot reach), pip.
    pipconf() { $VENV/bin/python -m pip config get "$1" 2>/dev/null | tr '\n' ' ' || true; }
    index=${PIP_INDEX_URL:-$(pipconf global.index-url)}
    extra=${PIP_EXTRA_INDEX_URL:-$(pipconf global.extra-index-url)}
    links=${PIP_FIND_LINKS:-$(pipconf global.find-links)}
    if $VENV/bin/python -m pip install -q "uv==$UV_VERSION" \
        && env UV_NATIVE_TLS=1 UV_INDEX_URL="$index" UV_EXTRA_INDEX_URL="$extra" \
           UV_FIND_LINKS="$links" ${PIP_CERT:+"SSL_CERT_FILE=$PIP_CERT"} \
           $VENV/bin/python -m uv pip install -q --compile-bytecode \
               --python $VENV/bin/python -r requirements.txt; then
        installer="$VENV/bin/python -m uv pip install -q --python $VENV/bin/python"
    else
        echo "deps: uv unavailable, installing with pip"
        $VENV/bin/python -m pip install -q -r requirements.txt
        installer="$VENV/bin/python -m pip install -q"
    fi
    # the project itself, editable: `import workflow` and the entry points
    # fragment-workflow / fragment-analysis work from anywhere
    log=$(mktemp)
    $installer --no-deps -e . >"$log" 2>&1 \
        || { cat "$log"; rm -f "$log"; exit 1; }
    rm -f "$log"
    echo "$want" > $STAMP
fi
# Debian's `lammps` Python module: link it into the venv (it is pure Python
# over ctypes and loads Debian's liblammps).
site=$($VENV/bin/python -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')
[ -e "$site/lammps" ] || ln -s /usr/lib/python3/dist-packages/lammps "$site/lammps"
