#!/usr/bin/env bash
# Regenerates the checked-in gRPC/protobuf code, Python and C#, from proto/protores/v1/*.proto.
#
# Python (server/protores/v1/*_pb2.py, *_pb2_grpc.py, *_pb2.pyi; import as protores.v1.*)
#   is made by protoc 3.21 with the grpc 1.51 Python plugin on purpose: its output imports
#   under protobuf >= 4.21 and grpcio >= 1.51 (Debian 12's packages), whereas newer tools
#   stamp a newer minimum runtime into every file. Two equivalent sources, first found wins:
#     * Debian's protobuf-compiler (protoc 3.21) + protobuf-compiler-grpc (grpc_python_plugin
#       1.51), the route on a machine without PyPI;
#     * grpcio-tools 1.51.3 (the same protoc and plugin) in its own venv
#       (PROTORES_GEN_VENV, default /tmp/protores-gen), created on first use from PyPI.
#   (Debian's python3-grpc-tools is 1.14, too old: it rejects proto3 `optional`.)
#
# C# (unity_client/com.protores.posing/Runtime/Core/Generated/Protores.cs, ProtoresGrpc.cs)
#   is made by the protoc and grpc_csharp_plugin that ship inside the Grpc.Tools NuGet
#   package the core csproj references (restored with `dotnet restore`), client stubs only.
#   Skipped with a warning where no `dotnet` is on PATH.
#
# Each output folder gets PROTO_SHA256, the hash of the .proto sources ("<sha256>  <path>"
# lines, file-name order), which tests/unit/test_proto.py compares so a contract change can
# never leave either side stale unnoticed.
#
# Usage: scripts/generate_proto.sh [--python-only|--csharp-only] [PY_OUT [CS_OUT]]
#   PY_OUT defaults to server/, CS_OUT to the package's Runtime/Core/Generated/.
set -euo pipefail
cd "$(dirname "$0")/.."
want_python=1
want_csharp=1
case "${1:-}" in
    --python-only) want_csharp=0; shift ;;
    --csharp-only) want_python=0; shift ;;
esac
py_out="${1:-server}"
cs_out="${2:-unity_client/com.protores.posing/Runtime/Core/Generated}"
sources=(proto/protores/v1/*.proto)

record_hash() {  # $1: folder to write PROTO_SHA256 into
    (cd proto && sha256sum protores/v1/*.proto) > "$1/PROTO_SHA256"
}

generate_python() {
    mkdir -p "$py_out/protores/v1"
    if command -v protoc >/dev/null && command -v grpc_python_plugin >/dev/null \
            && protoc --version | grep -q '^libprotoc 3\.21\.'; then
        protoc -Iproto --python_out="$py_out" --pyi_out="$py_out" --grpc_python_out="$py_out" \
            --plugin=protoc-gen-grpc_python="$(command -v grpc_python_plugin)" "${sources[@]}"
        tool="Debian protoc $(protoc --version | cut -d' ' -f2) + grpc_python_plugin"
    else
        venv="${PROTORES_GEN_VENV:-/tmp/protores-gen}"
        if ! "$venv/bin/python" -c "import grpc_tools, importlib.metadata as m; assert m.version('grpcio-tools') == '1.51.3'" 2>/dev/null; then
            python3 -m venv "$venv"
            "$venv/bin/pip" install -q "grpcio-tools==1.51.3"
        fi
        "$venv/bin/python" -m grpc_tools.protoc -Iproto \
            --python_out="$py_out" --grpc_python_out="$py_out" --pyi_out="$py_out" "${sources[@]}"
        tool="grpcio-tools 1.51.3"
    fi
    # The generated package needs an __init__ (protoc writes none).
    [ -f "$py_out/protores/v1/__init__.py" ] || printf '"""Generated protobuf/gRPC code for protores.v1 (see scripts/generate_proto.sh)."""\n' > "$py_out/protores/v1/__init__.py"
    record_hash "$py_out/protores/v1"
    echo "python: generated into $py_out/protores/v1 with $tool"
}

generate_csharp() {
    if ! command -v dotnet >/dev/null; then
        echo "C#: skipped, no dotnet on PATH (the checked-in C# code was left as it is)" >&2
        return
    fi
    local project=unity_client/dotnet/ProtoRes.Posing.Core/ProtoRes.Posing.Core.csproj
    dotnet restore -v q "$project" >/dev/null
    local tools
    tools="$(dotnet msbuild "$project" -getProperty:PkgGrpc_Tools)/tools/linux_x64"
    mkdir -p "$cs_out"
    "$tools/protoc" -Iproto --csharp_out="$cs_out" --grpc_out=no_server:"$cs_out" \
        --plugin=protoc-gen-grpc="$tools/grpc_csharp_plugin" "${sources[@]}"
    record_hash "$cs_out"
    echo "C#: generated into $cs_out with Grpc.Tools' protoc $("$tools/protoc" --version | cut -d' ' -f2)"
}

[ "$want_python" = 1 ] && generate_python
[ "$want_csharp" = 1 ] && generate_csharp
exit 0
