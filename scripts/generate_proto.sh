#!/usr/bin/env bash
# Regenerates the checked-in gRPC/protobuf Python code from proto/protores/v1/*.proto.
#
# The code is generated with grpcio-tools 1.51.3 (protoc 3.21) on purpose: its output
# imports under protobuf >= 4.21 and grpcio >= 1.51 (Debian 12's packages), whereas the
# newest grpcio-tools stamps a newer minimum runtime into every file. The tool lives in
# its own venv (PROTORES_GEN_VENV, default /tmp/protores-gen) so it never disturbs the
# project's environment; it is created on first use.
#
# Output: server/protores/v1/*_pb2.py, *_pb2_grpc.py (import as protores.v1.*) and
# server/protores/v1/PROTO_SHA256, the hash of the .proto sources that
# tests/test_proto.py compares against when it cannot regenerate.
#
# Usage: scripts/generate_proto.sh [OUT_DIR]   (OUT_DIR defaults to server/)
set -euo pipefail
cd "$(dirname "$0")/.."
out="${1:-server}"
venv="${PROTORES_GEN_VENV:-/tmp/protores-gen}"
if ! "$venv/bin/python" -c "import grpc_tools, importlib.metadata as m; assert m.version('grpcio-tools') == '1.51.3'" 2>/dev/null; then
    python3 -m venv "$venv"
    "$venv/bin/pip" install -q "grpcio-tools==1.51.3"
fi
mkdir -p "$out/protores/v1"
"$venv/bin/python" -m grpc_tools.protoc -Iproto \
    --python_out="$out" --grpc_python_out="$out" --pyi_out="$out" \
    proto/protores/v1/*.proto
# The generated package needs an __init__ (protoc writes none).
[ -f "$out/protores/v1/__init__.py" ] || printf '"""Generated protobuf/gRPC code for protores.v1 (see scripts/generate_proto.sh)."""\n' > "$out/protores/v1/__init__.py"
# Hash of the sources, in file-name order: "<sha256>  <path>" lines.
(cd proto && sha256sum protores/v1/*.proto) > "$out/protores/v1/PROTO_SHA256"
echo "generated into $out/protores/v1 with grpcio-tools 1.51.3"
