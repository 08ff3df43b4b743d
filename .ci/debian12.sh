#!/usr/bin/env bash
# Proves the runtime promise: the service runs on Debian 12's own python3 packages.
set -euo pipefail
cd "$(dirname "$0")/.."
export DEBIAN_FRONTEND=noninteractive
if ! /usr/bin/python3 -c "import torch, grpc, google.protobuf, numpy, pytest" 2>/dev/null; then
    apt-get update -q
    apt-get install -y -q python3-torch python3-grpcio python3-protobuf python3-numpy \
        python3-pytest python3-hypothesis python3-venv python3-setuptools
fi
rm -rf .venv-debian12
/usr/bin/python3 -m venv --system-site-packages .venv-debian12
# shellcheck disable=SC1091
. .venv-debian12/bin/activate
python -c "import torch, grpc, google.protobuf as pb, numpy; print('torch', torch.__version__, 'grpcio', grpc.__version__, 'protobuf', pb.__version__, 'numpy', numpy.__version__)"
# No dependencies from PyPI: only what Debian ships. No build isolation: Debian's setuptools.
python -m pip install -q --no-deps --no-build-isolation -e .
python -m pytest -m "service and not slow" -p no:cacheprovider
