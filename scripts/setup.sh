#!/usr/bin/env bash
# Set up ProtoRes in one command: a virtual environment with the project installed
# (editable), by the route this machine allows, chosen here and said:
#   * PyPI reachable -> a plain venv, torch's CPU wheel, then pip install -e ".[all]";
#   * no PyPI        -> Debian 12's own packages (apt, when missing: torch 1.13, grpcio 1.51,
#                       protobuf 4.21, numpy 1.24, OpenBLAS), a --system-site-packages venv,
#                       pip install --no-deps --no-build-isolation -e . (nothing from PyPI).
#
#   bash scripts/setup.sh                    # the venv .venv beside this folder
#   bash scripts/setup.sh --route debian     # or pypi: skip the probe
#   bash scripts/setup.sh --venv DIR --fresh # another folder; --fresh: remake it
#
# Running it again changes nothing that is already in place (packages present, the venv
# of the same route kept); the editable install is repeated, which also registers changed
# entry points.
set -euo pipefail
cd "$(dirname "$0")/.."

route=auto
venv=.venv
fresh=0
while [ $# -gt 0 ]; do
    case "$1" in
        --route) route="${2:?--route needs pypi or debian}"; shift 2 ;;
        --venv) venv="${2:?--venv needs a folder}"; shift 2 ;;
        --fresh) fresh=1; shift ;;
        -h|--help) sed -n '2,16p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
        *) echo "setup.sh: unknown argument $1 (see --help)" >&2; exit 2 ;;
    esac
done
case "$route" in auto|pypi|debian) ;; *) echo "setup.sh: --route must be pypi or debian, got $route" >&2; exit 2 ;; esac

# Debian 12's packages for the no-PyPI route (the runtime, training, tests, the proto compilers).
DEBIAN_PACKAGES=(python3-torch python3-grpcio python3-protobuf python3-numpy python3-tqdm python3-matplotlib
                 python3-pytest python3-hypothesis python3-pytest-timeout python3-venv python3-setuptools
                 python3-pip protobuf-compiler protobuf-compiler-grpc libopenblas0-pthread)

pypi_reachable() {
    local probe
    probe="$(mktemp -d)"
    # A tiny pure-Python wheel; a machine without PyPI refuses at once. No local wheel
    # folder (PIP_FIND_LINKS) may answer for the index.
    if PIP_FIND_LINKS= timeout 60 python3 -m pip download -q --retries 1 --timeout 15 --no-deps --no-cache-dir \
            -d "$probe" "six==1.16.0" >/dev/null 2>&1; then
        rm -rf "$probe"; return 0
    fi
    rm -rf "$probe"; return 1
}

# The venv, kept when it is already one of this route (system site packages or not).
make_venv() {
    local python="$1" system_site="$2" config="$venv/pyvenv.cfg"
    if [ "$fresh" -eq 0 ] && [ -x "$venv/bin/python" ] && [ -f "$config" ] \
            && grep -qi "^include-system-site-packages *= *$system_site" "$config"; then
        echo "== venv: $venv (kept)"
        return
    fi
    rm -rf "$venv"
    if [ "$system_site" = true ]; then
        "$python" -m venv --system-site-packages "$venv"
    else
        "$python" -m venv "$venv"
    fi
    echo "== venv: $venv (made)"
}

if [ "$route" = auto ]; then
    if pypi_reachable; then route=pypi; else route=debian; fi
    echo "== route: $route (PyPI $( [ "$route" = pypi ] && echo reachable || echo not reachable ))"
else
    echo "== route: $route (as asked)"
fi

if [ "$route" = debian ]; then
    if ! /usr/bin/python3 -c "import torch, grpc, google.protobuf, numpy, tqdm, matplotlib, pytest, hypothesis, pytest_timeout" 2>/dev/null \
            || ! command -v grpc_python_plugin >/dev/null \
            || ! dpkg -s libopenblas0-pthread >/dev/null 2>&1; then
        sudo_=""
        if [ "$(id -u)" -ne 0 ]; then sudo_="sudo"; fi
        echo "== apt: installing Debian 12's packages"
        $sudo_ env DEBIAN_FRONTEND=noninteractive apt-get update -q
        $sudo_ env DEBIAN_FRONTEND=noninteractive apt-get install -y -q "${DEBIAN_PACKAGES[@]}"
    else
        echo "== apt: Debian 12's packages already installed"
    fi
    make_venv /usr/bin/python3 true
    # No dependencies from PyPI: only what Debian ships. No build isolation: Debian's setuptools.
    "$venv/bin/python" -m pip install -q --no-deps --no-build-isolation -e .
else
    make_venv python3 false
    # torch first, the CPU build, so that pip does not pick PyPI's multi-GB CUDA build.
    if ! "$venv/bin/python" -c "import torch" 2>/dev/null; then
        "$venv/bin/python" -m pip install -q torch --index-url https://download.pytorch.org/whl/cpu
    fi
    "$venv/bin/python" -m pip install -q -e ".[all]"
fi

"$venv/bin/python" -c "import torch, grpc, google.protobuf as pb, numpy, protores; print('== installed: protores', protores.__version__, '| torch', torch.__version__, '| grpcio', grpc.__version__, '| protobuf', pb.__version__, '| numpy', numpy.__version__)"
echo "== next: . $venv/bin/activate && protores serve   (tests: python -m pytest)"
