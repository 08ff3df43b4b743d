#!/usr/bin/env bash
# The project on Debian 12's own python3 packages (torch 1.13, grpcio 1.51, protobuf 4.21,
# numpy 1.24): a --system-site-packages venv, the project installed --no-deps, nothing from
# PyPI (scripts/setup.sh --route debian, which installs the packages with apt where they
# are missing).
#
#   bash .ci/debian12.sh service   # only the service tests (the runtime promise), with the
#                                  # training package unimportable (tests/runtime_only.py)
#   bash .ci/debian12.sh full      # the README's default suite, then the slow tests
#
# Leaves the venv at .venv-debian12 (the C# tests use its python to run the server).
set -euo pipefail
cd "$(dirname "$0")/.."
suite="${1:-service}"
# The README's one-command set-up, its Debian route, into a fresh venv (apt where missing).
bash scripts/setup.sh --route debian --venv .venv-debian12 --fresh
# shellcheck disable=SC1091
. .venv-debian12/bin/activate
# Debian's torch calls the system libblas.so.3: libopenblas0-pthread makes it OpenBLAS
# (update-alternatives picks it on install), about 5x the reference BLAS for training.
python -c "import torch; from protores.cpu_threads import system_openblas_threads as n; t = n(); print('system BLAS:', 'reference (slow)' if t is None else f'OpenBLAS, {t} threads by default')"
case "$suite" in
    service)
        # The runtime alone: protores_training blocked, its test modules not collected.
        PYTHONPATH="$PWD/tests${PYTHONPATH:+:$PYTHONPATH}" \
            python -m pytest -m "service and not slow" -p no:cacheprovider -p runtime_only
        ;;
    full)
        echo "== Debian packages: default test suite (README: python -m pytest)"
        python -m pytest
        echo "== Debian packages: slow tests (training runs, full-dataset builds)"
        rc=0
        python -m pytest -m slow -p no:cacheprovider || rc=$?
        # exit code 5 = no slow test collected; anything else non-zero fails CI
        if [ "$rc" -ne 0 ] && [ "$rc" -ne 5 ]; then exit "$rc"; fi
        ;;
    *)
        echo "usage: .ci/debian12.sh service|full" >&2
        exit 2
        ;;
esac
