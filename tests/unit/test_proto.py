"""The checked-in generated code matches proto/protores/v1/*.proto and imports on old runtimes.

Three checks for the Python code, the first two always run, and one for the Unity
package's C# code (same recorded hash, every message and rpc present):

* the sources' sha256 equals ``server/protores/v1/PROTO_SHA256`` (written by
  ``scripts/generate_proto.sh``, so editing a .proto without regenerating fails);
* every message, field number, enum value and RPC declared in the .proto text exists in
  the generated descriptor (catches hand-edited or stale generated code);
* where grpcio-tools 1.51.3 can be found (this interpreter, ``$PROTORES_GEN_PYTHON``,
  or the script's venv ``/tmp/protores-gen``) or Debian 12's protoc 3.21 with
  grpc_python_plugin (the same generator), the code is regenerated into a temporary
  directory and must be byte-identical. (grpcio-tools 1.51.3 needs protobuf < 5, so it
  cannot live in the project's own environment; hence the hash as the CI check.)
"""
from __future__ import annotations

import hashlib
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from protores.v1 import protores_pb2 as pb

pytestmark = pytest.mark.service

REPO = Path(__file__).resolve().parents[2]
PROTO_DIR = REPO / "proto"
GENERATED = REPO / "server" / "protores" / "v1"
SOURCES = sorted((PROTO_DIR / "protores" / "v1").glob("*.proto"))


def test_proto_sources_match_the_recorded_hash():
    recorded = {}
    for line in (GENERATED / "PROTO_SHA256").read_text().splitlines():
        digest, name = line.split()
        recorded[name] = digest
    actual = {str(p.relative_to(PROTO_DIR)): hashlib.sha256(p.read_bytes()).hexdigest() for p in SOURCES}
    assert actual == recorded, "proto sources changed: run scripts/generate_proto.sh"


def _strip_comments(text: str) -> str:
    return re.sub(r"//[^\n]*", "", text)


def test_generated_descriptor_declares_everything_in_the_proto():
    text = _strip_comments((PROTO_DIR / "protores" / "v1" / "protores.proto").read_text())
    file = pb.DESCRIPTOR
    for kind, name, body in re.findall(r"\b(message|enum|service)\s+(\w+)\s*\{((?:[^{}]|\{[^{}]*\})*)\}", text):
        if kind == "message":
            descriptor = file.message_types_by_name[name]
            fields = re.findall(r"(?:repeated\s+|optional\s+)?[\w.]+\s+(\w+)\s*=\s*(\d+)\s*;", body)
            assert {f.name: f.number for f in descriptor.fields} == {n: int(v) for n, v in fields}, name
        elif kind == "enum":
            values = dict((n, int(v)) for n, v in re.findall(r"(\w+)\s*=\s*(\d+)\s*;", body))
            assert {v.name: v.number for v in file.enum_types_by_name[name].values} == values
        else:
            rpcs = re.findall(r"rpc\s+(\w+)\s*\(", body)
            assert sorted(m.name for m in file.services_by_name[name].methods) == sorted(rpcs)


def test_generated_code_stamps_no_newer_runtime_minimum():
    pb2 = (GENERATED / "protores_pb2.py").read_text()
    grpc_code = (GENERATED / "protores_pb2_grpc.py").read_text()
    assert "runtime_version" not in pb2, "generated with a protoc that requires a newer protobuf"
    assert "GRPC_GENERATED_VERSION" not in grpc_code, "generated with a grpcio-tools newer than 1.51"


def _generator_python():
    candidates = [os.environ.get("PROTORES_GEN_PYTHON"), sys.executable, "/tmp/protores-gen/bin/python"]
    for python in candidates:
        if not python or not Path(python).exists():
            continue
        probe = subprocess.run(
            [python, "-c", "import importlib.metadata as m; print(m.version('grpcio-tools'))"],
            capture_output=True, text=True)
        if probe.returncode == 0 and probe.stdout.strip() == "1.51.3":
            return python
    return None


def _debian_protoc():
    """Debian 12's protoc 3.21 + grpc_python_plugin 1.51: the same generator as grpcio-tools 1.51.3."""
    protoc, plugin = shutil.which("protoc"), shutil.which("grpc_python_plugin")
    if not protoc or not plugin:
        return None
    version = subprocess.run([protoc, "--version"], capture_output=True, text=True).stdout
    return (protoc, plugin) if version.startswith("libprotoc 3.21.") else None


def test_regenerating_reproduces_the_checked_in_code(tmp_path):
    outputs = [f"--python_out={tmp_path}", f"--grpc_python_out={tmp_path}", f"--pyi_out={tmp_path}"]
    names = [str(p.relative_to(PROTO_DIR)) for p in SOURCES]
    python, debian = _generator_python(), _debian_protoc()
    if python is not None:
        command = [python, "-m", "grpc_tools.protoc", f"-I{PROTO_DIR}", *outputs, *names]
    elif debian is not None:
        protoc, plugin = debian
        command = [protoc, f"-I{PROTO_DIR}", *outputs, f"--plugin=protoc-gen-grpc_python={plugin}", *names]
    else:
        pytest.skip("neither grpcio-tools 1.51.3 nor Debian's protoc 3.21 + grpc_python_plugin "
                    "(the hash check above covers CI)")
    subprocess.run(command, check=True, cwd=str(PROTO_DIR))
    fresh = sorted((tmp_path / "protores" / "v1").glob("*.py*"))
    assert fresh
    for path in fresh:
        assert path.read_bytes() == (GENERATED / path.name).read_bytes(), f"{path.name} is stale"


CSHARP_GENERATED = REPO / "unity_client" / "com.protores.posing" / "Runtime" / "Core" / "Generated"


def test_csharp_generated_code_matches_the_proto():
    """The Unity package's checked-in C# code was generated from today's .proto."""
    recorded = (CSHARP_GENERATED / "PROTO_SHA256").read_text()
    assert recorded == (GENERATED / "PROTO_SHA256").read_text(), (
        "the C# generated code is stale (proto changed): run scripts/generate_proto.sh on a machine with dotnet")
    code = (CSHARP_GENERATED / "Protores.cs").read_text() + (CSHARP_GENERATED / "ProtoresGrpc.cs").read_text()
    text = _strip_comments((PROTO_DIR / "protores" / "v1" / "protores.proto").read_text())
    for name in re.findall(r"\b(?:message|enum)\s+(\w+)", text):
        assert f" {name} " in code or f" {name}:" in code, f"{name} missing from the C# code"
    for rpc in re.findall(r"rpc\s+(\w+)\s*\(", text):
        assert f"__Method_{rpc}" in code, f"rpc {rpc} missing from the C# code"
