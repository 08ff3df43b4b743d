"""Lint of the Unity package ``unity_client/com.protores.posing`` (no Unity, no dotnet).

Unity itself cannot run here, so what a broken package would only show inside Unity is
checked from the files:

* every imported file and folder has a ``.meta`` and no ``.meta`` is orphaned (Unity
  ignores assets without one in a git package); each is well formed, GUIDs unique;
* every asmdef reference (by name or ``GUID:``) resolves to an asmdef of the package or a
  known Unity/third-party assembly; precompiled references name known NuGet DLLs; the
  editor and test assemblies are editor-only; every script lies under an asmdef;
* ``package.json`` has the UPM fields, a semver version, registry-only dependencies and
  sample paths that exist;
* no compiled binaries and no ``bin/``/``obj/`` inside the package (NuGet DLLs come from
  UnityNuGet or NuGetForUnity, never bundled);
* the core is engine-free: ``noEngineReferences`` and no UnityEngine/UnityEditor in its code;
* the checked-in C# generated code matches ``proto/`` (``Generated/PROTO_SHA256``).

``lint_package`` returns every problem as a line; the last tests break a copy of the
package in each way and assert the lint reports it, so no check passes vacuously.
"""
from __future__ import annotations

import hashlib
import importlib.util
import json
import re
import shutil
from pathlib import Path
from typing import Callable, Dict, List

import pytest

REPO = Path(__file__).resolve().parents[2]
PACKAGE = REPO / "unity_client" / "com.protores.posing"
PROTO = REPO / "proto"
CORE = "Runtime/Core"

_spec = importlib.util.spec_from_file_location("unity_meta", REPO / "scripts" / "unity_meta.py")
unity_meta = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(unity_meta)

# Assemblies an asmdef may name that live outside this package.
KNOWN_ASSEMBLIES = {
    "UnityEngine.TestRunner",  # Unity Test Framework
    "UnityEditor.TestRunner",
    "Cysharp.Net.Http.YetAnotherHttpHandler",  # YAHH, installed by git URL
}
# Precompiled DLLs an asmdef may name: the NuGet packages the core csproj restores for
# netstandard2.1 (Google.Protobuf 3.36.2, Grpc.Net.Client 2.85.0 and their dependencies
# that .NET Standard 2.1 does not already contain) and NUnit from the Test Framework.
KNOWN_PRECOMPILED = {
    "Google.Protobuf.dll",
    "Grpc.Core.Api.dll",
    "Grpc.Net.Client.dll",
    "Grpc.Net.Common.dll",
    "Microsoft.Extensions.Logging.Abstractions.dll",
    "Microsoft.Extensions.DependencyInjection.Abstractions.dll",
    "System.Diagnostics.DiagnosticSource.dll",
    "System.Runtime.CompilerServices.Unsafe.dll",
    "nunit.framework.dll",
}
CORE_NEEDS = {"Google.Protobuf.dll", "Grpc.Core.Api.dll", "Grpc.Net.Client.dll", "Grpc.Net.Common.dll"}
BINARY_SUFFIXES = (".dll", ".so", ".dylib", ".bundle", ".exe", ".pdb", ".a", ".lib")
BUILD_FOLDERS = {"bin", "obj"}
SEMVER = re.compile(r"^(0|[1-9]\d*)\.(0|[1-9]\d*)\.(0|[1-9]\d*)(-[0-9A-Za-z.-]+)?(\+[0-9A-Za-z.-]+)?$")
PACKAGE_NAME = re.compile(r"^[a-z0-9][a-z0-9-]*(\.[a-z0-9][a-z0-9-]*){2,}$")
GUID = re.compile(r"^[0-9a-f]{32}$")


def _rel(path: Path, package: Path) -> str:
    return path.relative_to(package).as_posix()


def _read_json(path: Path, package: Path, problems: List[str]):
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as error:
        problems.append(f"json: {_rel(path, package)} is not valid JSON ({error})")
        return None


def check_metas(package: Path) -> List[str]:
    problems = []
    missing, orphans = unity_meta.scan(package)
    problems += [f"meta: missing .meta for {_rel(a, package)}" for a in missing]
    problems += [f"meta: orphan {_rel(m, package)}" for m in orphans]
    seen: Dict[str, str] = {}
    for meta in sorted(package.rglob("*.meta")):
        rel = _rel(meta, package)
        lines = meta.read_text(encoding="utf-8").splitlines()
        if not lines or lines[0] != "fileFormatVersion: 2":
            problems.append(f"meta: {rel} does not start with 'fileFormatVersion: 2'")
        guids = [line[len("guid: "):] for line in lines if line.startswith("guid: ")]
        if len(guids) != 1 or not GUID.match(guids[0]):
            problems.append(f"meta: {rel} has no well-formed guid (32 lowercase hex)")
            continue
        if guids[0] in seen:
            problems.append(f"meta: duplicate GUID {guids[0]} in {seen[guids[0]]} and {rel}")
        seen.setdefault(guids[0], rel)
        asset = Path(str(meta)[: -len(".meta")])
        if asset.exists() and asset.is_dir() != ("folderAsset: yes" in lines):
            problems.append(f"meta: {rel} says folderAsset {'no' if asset.is_dir() else 'yes'} "
                            f"but {_rel(asset, package)} is {'a folder' if asset.is_dir() else 'a file'}")
    return problems


def _asmdefs(package: Path, problems: List[str]) -> Dict[Path, dict]:
    found = {}
    for path in sorted(package.rglob("*.asmdef")):
        if any(unity_meta.is_ignored_name(p.name, True) for p in path.relative_to(package).parents if p.name):
            continue
        data = _read_json(path, package, problems)
        if data is not None:
            found[path] = data
    return found


def _meta_guid(asset: Path):
    meta = Path(str(asset) + ".meta")
    if not meta.is_file():
        return None
    for line in meta.read_text(encoding="utf-8").splitlines():
        if line.startswith("guid: "):
            return line[len("guid: "):]
    return None


def check_asmdefs(package: Path) -> List[str]:
    problems: List[str] = []
    asmdefs = _asmdefs(package, problems)
    by_name: Dict[str, Path] = {}
    by_guid = {}
    for path, data in asmdefs.items():
        name = data.get("name")
        rel = _rel(path, package)
        if not name:
            problems.append(f"asmdef: {rel} has no name")
            continue
        if name in by_name:
            problems.append(f"asmdef: name {name} used by {_rel(by_name[name], package)} and {rel}")
        by_name[name] = path
        if path.stem != name:
            problems.append(f"asmdef: {rel} defines {name}; name the file after the assembly")
        guid = _meta_guid(path)
        if guid:
            by_guid[guid] = name
    for path, data in asmdefs.items():
        rel = _rel(path, package)
        for reference in data.get("references", []):
            if reference.startswith("GUID:"):
                if reference[len("GUID:"):] not in by_guid:
                    problems.append(f"asmdef: {rel} references unknown {reference}")
            elif reference not in by_name and reference not in KNOWN_ASSEMBLIES:
                problems.append(f"asmdef: {rel} references unknown assembly {reference}")
        precompiled = data.get("precompiledReferences", [])
        if precompiled and not data.get("overrideReferences"):
            problems.append(f"asmdef: {rel} lists precompiledReferences without overrideReferences")
        for dll in precompiled:
            if dll not in KNOWN_PRECOMPILED:
                problems.append(f"asmdef: {rel} references unknown precompiled {dll}")
        top = path.relative_to(package).parts[0]
        if top in ("Editor", "Tests") and data.get("includePlatforms") != ["Editor"]:
            problems.append(f"asmdef: {rel} must be editor-only (includePlatforms [\"Editor\"])")
        if top == "Tests" and "UNITY_INCLUDE_TESTS" not in data.get("defineConstraints", []):
            problems.append(f"asmdef: {rel} needs defineConstraints UNITY_INCLUDE_TESTS")
    core = package / CORE / "ProtoRes.Posing.Core.asmdef"
    if core not in asmdefs:
        problems.append(f"asmdef: {CORE}/ProtoRes.Posing.Core.asmdef is missing")
    else:
        data = asmdefs[core]
        if data.get("noEngineReferences") is not True:
            problems.append("core: ProtoRes.Posing.Core.asmdef must set noEngineReferences: true")
        lacking = CORE_NEEDS - set(data.get("precompiledReferences", []))
        if lacking:
            problems.append(f"asmdef: the core does not reference {sorted(lacking)}")
    # A script outside every asmdef would land in no (or the wrong) assembly.
    folders = {p.parent for p in asmdefs}
    for script in sorted(package.rglob("*.cs")):
        if any(unity_meta.is_ignored_name(p, True) for p in script.relative_to(package).parts[:-1]):
            continue
        if not any(folder == script.parent or folder in script.parents for folder in folders):
            problems.append(f"asmdef: {_rel(script, package)} is under no asmdef")
    return problems


def check_package_json(package: Path) -> List[str]:
    problems: List[str] = []
    path = package / "package.json"
    if not path.is_file():
        return ["package.json: missing"]
    data = _read_json(path, package, problems)
    if not isinstance(data, dict):
        return problems or ["package.json: not an object"]
    for field in ("name", "version", "displayName", "description", "unity"):
        if not isinstance(data.get(field), str) or not data[field].strip():
            problems.append(f"package.json: missing or empty {field}")
    if isinstance(data.get("name"), str) and not PACKAGE_NAME.match(data["name"]):
        problems.append(f"package.json: name {data['name']!r} is not lowercase reverse-DNS")
    if isinstance(data.get("version"), str) and not SEMVER.match(data["version"]):
        problems.append(f"package.json: version {data['version']!r} is not semver")
    if isinstance(data.get("unity"), str) and not re.match(r"^\d{4}\.\d+$", data["unity"]):
        problems.append(f"package.json: unity {data['unity']!r} is not like '2022.3'")
    for dependency, version in (data.get("dependencies") or {}).items():
        if not isinstance(version, str) or not SEMVER.match(version):
            problems.append(f"package.json: dependency {dependency} is {version!r}, not a registry version "
                            "(git URLs belong in a project's manifest.json only)")
    for sample in data.get("samples", []):
        where = sample.get("path", "")
        if not sample.get("displayName") or not where:
            problems.append(f"package.json: sample {sample!r} needs displayName and path")
        elif not where.startswith("Samples~/") or not (package / where).is_dir():
            problems.append(f"package.json: sample path {where} does not exist under Samples~/")
    return problems


def check_no_binaries(package: Path) -> List[str]:
    problems = []
    for path in sorted(package.rglob("*")):
        rel = _rel(path, package)
        if path.is_dir() and path.name.lower() in BUILD_FOLDERS:
            problems.append(f"binary: build output folder {rel}/ inside the package")
        elif path.is_file() and path.name.lower().endswith(BINARY_SUFFIXES):
            problems.append(f"binary: {rel} inside the package (depend on NuGet packages, never bundle them)")
    return problems


def _code_without_comments(text: str) -> str:
    return re.sub(r"//[^\n]*", "", re.sub(r"/\*.*?\*/", "", text, flags=re.S))


def check_core_engine_free(package: Path) -> List[str]:
    problems = []
    for path in sorted((package / CORE).rglob("*.cs")):
        code = _code_without_comments(path.read_text(encoding="utf-8"))
        for word in ("UnityEngine", "UnityEditor"):
            if re.search(rf"\b{word}\b", code):
                problems.append(f"core: {_rel(path, package)} uses {word} (the core must stay engine-free)")
    return problems


def expected_proto_hash(proto: Path) -> str:
    """What scripts/generate_proto.sh writes: ``(cd proto && sha256sum protores/v1/*.proto)``."""
    return "".join(f"{hashlib.sha256(p.read_bytes()).hexdigest()}  {p.relative_to(proto).as_posix()}\n"
                   for p in sorted((proto / "protores" / "v1").glob("*.proto")))


def check_generated_fresh(package: Path, proto: Path) -> List[str]:
    recorded = package / CORE / "Generated" / "PROTO_SHA256"
    if not recorded.is_file():
        return [f"generated: {_rel(recorded, package)} is missing: run scripts/generate_proto.sh"]
    if recorded.read_text(encoding="utf-8") != expected_proto_hash(proto):
        return ["generated: C# code is stale (PROTO_SHA256 differs from proto/protores/v1/*.proto): "
                "run scripts/generate_proto.sh"]
    return []


CHECKS: Dict[str, Callable[[Path], List[str]]] = {
    "metas": check_metas,
    "asmdefs": check_asmdefs,
    "package_json": check_package_json,
    "no_binaries": check_no_binaries,
    "core_engine_free": check_core_engine_free,
}


def lint_package(package: Path, proto: Path = PROTO) -> List[str]:
    """Every problem found in the package, one line each (empty when it is clean)."""
    problems: List[str] = []
    for check in CHECKS.values():
        problems += check(package)
    return problems + check_generated_fresh(package, proto)


# --- the package as checked in ------------------------------------------------------------

@pytest.mark.parametrize("name", sorted(CHECKS))
def test_package_passes(name):
    assert CHECKS[name](PACKAGE) == []


def test_csharp_generated_code_matches_the_proto():
    assert check_generated_fresh(PACKAGE, PROTO) == []


def test_core_asmdef_is_engine_free_and_names_the_nuget_dlls():
    data = json.loads((PACKAGE / CORE / "ProtoRes.Posing.Core.asmdef").read_text())
    assert data["noEngineReferences"] is True and data["overrideReferences"] is True
    assert CORE_NEEDS <= set(data["precompiledReferences"])


def test_meta_guids_are_the_deterministic_ones():
    """A .meta made by scripts/unity_meta.py keeps the md5-of-path GUID; a different one
    means it was hand-made or copied with its asset from elsewhere (allowed only if a
    person meant it: then list it here)."""
    name = unity_meta.package_name(PACKAGE)
    for asset in unity_meta.assets(PACKAGE):
        rel = _rel(asset, PACKAGE)
        assert _meta_guid(asset) == unity_meta.guid_for(name, rel), rel


# --- each check can fail ------------------------------------------------------------------

def _write(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text, encoding="utf-8")


def _edit_json(path: Path, change) -> None:
    data = json.loads(path.read_text(encoding="utf-8"))
    change(data)
    path.write_text(json.dumps(data), encoding="utf-8")


def _duplicate_guid(pkg: Path) -> None:
    source = (pkg / "Runtime.meta").read_text()
    target = pkg / "Tests.meta"
    guid = re.search(r"guid: (\w+)", source).group(1)
    target.write_text(re.sub(r"guid: \w+", f"guid: {guid}", target.read_text()))


def _stale_proto(pkg: Path, proto: Path) -> None:
    source = sorted((proto / "protores" / "v1").glob("*.proto"))[0]
    source.write_text(source.read_text() + "\n// changed\n")


BREAKAGES = {
    "missing meta": (lambda pkg, proto: (pkg / "README.md.meta").unlink(), "missing .meta for README.md"),
    "missing folder meta": (lambda pkg, proto: (pkg / "Runtime" / "Core.meta").unlink(), "missing .meta for Runtime/Core"),
    "orphan meta": (lambda pkg, proto: _write(pkg / "Gone.cs.meta", (pkg / "README.md.meta").read_text()),
                    "orphan Gone.cs.meta"),
    "duplicate guid": (lambda pkg, proto: _duplicate_guid(pkg), "duplicate GUID"),
    "malformed guid": (lambda pkg, proto: _write(pkg / "README.md.meta", "fileFormatVersion: 2\nguid: XYZ\n"),
                       "no well-formed guid"),
    "dll": (lambda pkg, proto: _write(pkg / "Runtime" / "Plugins" / "Google.Protobuf.dll", "MZ"),
            "binary: Runtime/Plugins/Google.Protobuf.dll"),
    "obj folder": (lambda pkg, proto: _write(pkg / "Runtime" / "Core" / "obj" / "x.txt", "x"),
                   "build output folder Runtime/Core/obj/"),
    "native lib in a ~ folder": (lambda pkg, proto: _write(pkg / "Samples~" / "libx.so", "x"), "binary: Samples~/libx.so"),
    "unknown asmdef reference": (
        lambda pkg, proto: _edit_json(pkg / "Editor" / "ProtoRes.Posing.Editor.asmdef",
                                      lambda d: d["references"].append("ProtoRes.Nope")),
        "references unknown assembly ProtoRes.Nope"),
    "unknown GUID reference": (
        lambda pkg, proto: _edit_json(pkg / "Editor" / "ProtoRes.Posing.Editor.asmdef",
                                      lambda d: d["references"].append("GUID:" + "0" * 32)),
        "references unknown GUID:"),
    "unknown precompiled dll": (
        lambda pkg, proto: _edit_json(pkg / CORE / "ProtoRes.Posing.Core.asmdef",
                                      lambda d: d["precompiledReferences"].append("Grpc.Core.dll")),
        "unknown precompiled Grpc.Core.dll"),
    "engine references in core": (
        lambda pkg, proto: _edit_json(pkg / CORE / "ProtoRes.Posing.Core.asmdef",
                                      lambda d: d.update(noEngineReferences=False)),
        "noEngineReferences: true"),
    "editor asmdef for players": (
        lambda pkg, proto: _edit_json(pkg / "Editor" / "ProtoRes.Posing.Editor.asmdef",
                                      lambda d: d.update(includePlatforms=[])),
        "must be editor-only"),
    "script under no asmdef": (lambda pkg, proto: _write(pkg / "Runtime" / "Loose.cs", "class Loose {}\n"),
                               "Runtime/Loose.cs is under no asmdef"),
    "UnityEngine in core": (
        lambda pkg, proto: _write(pkg / CORE / "Leak.cs", "// fine: UnityEngine in a comment\nusing UnityEngine;\n"),
        "Runtime/Core/Leak.cs uses UnityEngine"),
    "invalid package.json": (lambda pkg, proto: _write(pkg / "package.json", "{ not json"), "not valid JSON"),
    "bad version": (lambda pkg, proto: _edit_json(pkg / "package.json", lambda d: d.update(version="0.1")),
                    "not semver"),
    "missing displayName": (lambda pkg, proto: _edit_json(pkg / "package.json", lambda d: d.pop("displayName")),
                            "missing or empty displayName"),
    "git dependency": (
        lambda pkg, proto: _edit_json(pkg / "package.json", lambda d: d.update(
            dependencies={"com.cysharp.yetanotherhttphandler": "https://github.com/Cysharp/YetAnotherHttpHandler.git"})),
        "not a registry version"),
    "missing sample folder": (lambda pkg, proto: shutil.rmtree(pkg / "Samples~" / "BasicPosing"),
                              "sample path Samples~/BasicPosing does not exist"),
    "stale generated code": (lambda pkg, proto: _stale_proto(pkg, proto), "run scripts/generate_proto.sh"),
}


@pytest.fixture
def broken_copy(tmp_path):
    package = tmp_path / "com.protores.posing"
    proto = tmp_path / "proto"
    shutil.copytree(PACKAGE, package, ignore=shutil.ignore_patterns("bin", "obj"))
    shutil.copytree(PROTO, proto)
    return package, proto


def test_the_unbroken_copy_is_clean(broken_copy):
    package, proto = broken_copy
    assert lint_package(package, proto) == []


@pytest.mark.parametrize("breakage", sorted(BREAKAGES))
def test_lint_reports(breakage, broken_copy):
    package, proto = broken_copy
    breaks, expected = BREAKAGES[breakage]
    breaks(package, proto)
    problems = lint_package(package, proto)
    assert any(expected in p for p in problems), problems


def test_unity_meta_check_fails_then_regenerates_the_same_guids(broken_copy, capsys):
    package, _ = broken_copy
    meta = package / "Runtime" / "Core" / "Kinematics" / "SolvedPose.cs.meta"
    original = meta.read_text()
    meta.unlink()
    _write(package / "Runtime" / "Old.cs.meta", original)
    assert unity_meta.main(["--check", str(package)]) == 1
    out = capsys.readouterr().out
    assert "missing .meta: Runtime/Core/Kinematics/SolvedPose.cs" in out
    assert "orphan .meta: Runtime/Old.cs.meta" in out
    assert unity_meta.main([str(package)]) == 0
    assert meta.read_text() == original  # same GUID, same bytes
    assert not (package / "Runtime" / "Old.cs.meta").exists()
    assert unity_meta.main(["--check", str(package)]) == 0
