#!/usr/bin/env python3
"""Name-only stubs of the Unity namespaces the package imports, for the compile check.

    python3 unity_type_names.py extract REPO [REF]   # REF defaults to 2022.3
    python3 unity_type_names.py write

``extract`` reads Unity's C# reference source (a clone of
github.com/Unity-Technologies/UnityCsReference, at branch REF) and writes, for each
namespace in NAMESPACES, ``TypeNames/<namespace>.txt``: one public top-level type a line,
``<assembly> <kind> <name> <arity>`` (assembly ``UnityEngine`` or ``UnityEditor``, from
where the source lies). Only names are taken, never code.

``write`` turns those lists into ``UnityStubs/TypeNames/<assembly>.<namespace>.g.cs``: one
empty public type per name, minus the names the hand-written stubs in ``UnityStubs/``
already declare (with the members the package uses). Run it after adding a type to a
hand-written stub, or after adding a namespace to NAMESPACES (then ``extract`` first).
Unity's own type names are all there so that a name clash Unity would report (CS0104, e.g.
``Random`` under ``using System; using UnityEngine;``) is reported here too.
Standard library only.
"""
from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
LISTS = HERE / "TypeNames"
STUBS = HERE / "UnityStubs"
OUT = STUBS / "TypeNames"

# Every Unity namespace a `using` of the package names (Runtime/Unity, Editor, Samples~, Tests).
NAMESPACES = [
    "UnityEngine",
    "UnityEngine.UIElements",
    "UnityEditor",
    "UnityEditor.EditorTools",
    "UnityEditor.Build",
    "UnityEditor.Build.Reporting",
    "UnityEditor.UnityLinker",
    # Also the Unity Test Framework's namespace (com.unity.test-framework, a package, not in
    # UnityCsReference): only UnityEngine's own types of it are listed; the framework's are
    # declared by hand in UnityStubs/TestRunner/.
    "UnityEngine.TestTools",
]

# Hand-written stubs of the Unity Test Framework package: not in UnityCsReference, so not "strays".
TEST_FRAMEWORK_STUBS = STUBS / "TestRunner"

KINDS = ("class", "struct", "interface", "enum", "delegate")
MODIFIERS = {"public", "internal", "private", "protected", "static", "sealed", "abstract",
             "partial", "unsafe", "new", "readonly", "ref", "extern"}
TOKEN = re.compile(r"[A-Za-z_@][A-Za-z0-9_]*|\S")


def strip(text: str) -> str:
    """Source without comments, string/char literals and preprocessor lines (both #if branches stay)."""
    text = re.sub(r"^\s*#.*$", "", text, flags=re.M)
    out, i, n = [], 0, len(text)
    while i < n:
        c = text[i]
        if text.startswith("//", i):
            j = text.find("\n", i)
            i = n if j < 0 else j
        elif text.startswith("/*", i):
            j = text.find("*/", i + 2)
            i = n if j < 0 else j + 2
        elif c == '"' or (c in "@$" and text[i + 1:i + 2] in ('"', "@", "$")):
            j = i
            verbatim = False
            while text[j] in "@$":
                verbatim |= text[j] == "@"
                j += 1
            j += 1
            while j < n:
                if verbatim and text.startswith('""', j):
                    j += 2
                elif not verbatim and text[j] == "\\":
                    j += 2
                elif text[j] == '"':
                    break
                else:
                    j += 1
            out.append('""')
            i = j + 1
        elif c == "'":
            j = i + 1
            while j < n and text[j] != "'":
                j += 2 if text[j] == "\\" else 1
            out.append("' '")
            i = j + 1
        else:
            out.append(c)
            i += 1
    return "".join(out)


def top_level_types(text: str):
    """(namespace, kind, name, arity, is_public) of each type declared directly in a namespace."""
    tokens = TOKEN.findall(strip(text))
    stack = []  # "ns:<name>" or "x"
    pending_ns = None
    i, n = 0, len(tokens)
    while i < n:
        t = tokens[i]
        in_ns = not stack or stack[-1].startswith("ns:")
        if t == "namespace":
            j, parts = i + 1, []
            while j < n and tokens[j] not in ("{", ";"):
                parts.append(tokens[j])
                j += 1
            pending_ns = "".join(parts)
            outer = stack[-1][3:] if stack and stack[-1].startswith("ns:") else ""
            pending_ns = (outer + "." if outer else "") + pending_ns
            if j < n and tokens[j] == ";":  # file-scoped
                stack.append("ns:" + pending_ns)
                pending_ns = None
            i = j
            continue
        if t == "{":
            stack.append("ns:" + pending_ns if pending_ns is not None else "x")
            pending_ns = None
        elif t == "}":
            if stack:
                stack.pop()
        elif t == "[" and in_ns:  # attribute
            depth, j = 0, i
            while j < n:
                depth += tokens[j] == "["
                depth -= tokens[j] == "]"
                if depth == 0:
                    break
                j += 1
            i = j
        elif in_ns and stack and (t in MODIFIERS or t in KINDS):
            j, mods = i, set()
            while j < n and tokens[j] in MODIFIERS:
                mods.add(tokens[j])
                j += 1
            if j < n and tokens[j] in KINDS:
                kind = tokens[j]
                j += 1
                if kind == "delegate":  # return type, then the name before '(' or '<'
                    k = j
                    while k < n and tokens[k] not in ("(",):
                        k += 1
                    name_at = k - 1
                    if tokens[name_at] == ">":
                        depth = 0
                        while True:
                            depth += tokens[name_at] == ">"
                            depth -= tokens[name_at] == "<"
                            name_at -= 1
                            if depth == 0:
                                break
                    name = tokens[name_at]
                    arity = count_arity(tokens, name_at + 1)
                    yield stack[-1][3:], kind, name, arity, "public" in mods
                    while k < n and tokens[k] != ";":
                        k += 1
                    i = k
                    continue
                name = tokens[j]
                arity = count_arity(tokens, j + 1)
                yield stack[-1][3:], kind, name, arity, "public" in mods
                # The type's body: its '{' is pushed as a non-namespace scope by the loop.
                while j < n and tokens[j] not in ("{", ";"):
                    j += 1
                i = j
                continue
        i += 1


def count_arity(tokens, at: int) -> int:
    if at >= len(tokens) or tokens[at] != "<":
        return 0
    depth, commas, j = 0, 0, at
    while j < len(tokens):
        depth += tokens[j] == "<"
        depth -= tokens[j] == ">"
        if depth == 1 and tokens[j] == ",":
            commas += 1
        if depth == 0:
            break
        j += 1
    return commas + 1


def is_editor_path(path: str) -> bool:
    parts = path.split("/")
    return (parts[0] == "Editor" or "Editor" in parts[1:]
            or (parts[0] == "Modules" and len(parts) > 1 and parts[1].endswith("Editor")))


def extract(repo: str, ref: str) -> None:
    files = subprocess.run(["git", "-C", repo, "ls-tree", "-r", "--name-only", ref],
                           check=True, capture_output=True, text=True).stdout.split("\n")
    files = [f for f in files if f.endswith(".cs") and not f.startswith(("Tools/", "artifacts/", "External/"))]
    batch = subprocess.run(["git", "-C", repo, "cat-file", "--batch"], check=True, capture_output=True,
                           input="".join(f"{ref}:{f}\n" for f in files).encode())
    data, pos, found = batch.stdout, 0, {ns: set() for ns in NAMESPACES}
    for f in files:
        header_end = data.index(b"\n", pos)
        size = int(data[pos:header_end].split()[2])
        text = data[header_end + 1:header_end + 1 + size].decode("utf-8", "replace")
        pos = header_end + 1 + size + 1
        for ns, kind, name, arity, public in top_level_types(text):
            if public and ns in found:
                assembly = "UnityEditor" if ns.startswith("UnityEditor") or is_editor_path(f) else "UnityEngine"
                found[ns].add((assembly, kind, name, arity))
    LISTS.mkdir(exist_ok=True)
    for ns, types in found.items():
        # One line per name and arity (a type declared in two #if branches, or partial, once).
        seen, lines = set(), []
        for assembly, kind, name, arity in sorted(types, key=lambda t: (t[2], t[3], t[0] != "UnityEngine", t[1])):
            if (name, arity) not in seen:
                seen.add((name, arity))
                lines.append(f"{assembly} {kind} {name} {arity}")
        (LISTS / f"{ns}.txt").write_text(
            f"# Public top-level types of namespace {ns} in UnityCsReference {ref}: assembly kind name arity.\n"
            f"# Written by unity_type_names.py extract; names only.\n" + "\n".join(lines) + "\n")
        print(f"{ns}: {len(lines)} types")


def write() -> None:
    declared, from_test_framework = set(), set()
    for stub in STUBS.rglob("*.cs"):
        if OUT in stub.parents:
            continue
        for ns, _kind, name, arity, _public in top_level_types(stub.read_text()):
            declared.add((ns, name, arity))
            if TEST_FRAMEWORK_STUBS in stub.parents:
                from_test_framework.add((ns, name, arity))
    OUT.mkdir(exist_ok=True)
    for old in OUT.glob("*.g.cs"):
        old.unlink()
    listed = set()
    for ns in NAMESPACES:
        by_assembly = {}
        for line in (LISTS / f"{ns}.txt").read_text().splitlines():
            if not line or line.startswith("#"):
                continue
            assembly, kind, name, arity = line.split()
            listed.add((ns, name, int(arity)))
            if (ns, name, int(arity)) not in declared:
                by_assembly.setdefault(assembly, []).append((kind, name, int(arity)))
        for assembly, types in by_assembly.items():
            body = []
            for kind, name, arity in types:
                params = "" if arity == 0 else "<" + ", ".join(f"T{k}" for k in range(arity)) + ">"
                if kind == "delegate":
                    body.append(f"    public delegate void {name}{params}();")
                elif kind == "enum":
                    body.append(f"    public enum {name} {{ }}")
                else:
                    body.append(f"    public {kind} {name}{params} {{ }}")
            (OUT / f"{assembly}.{ns}.g.cs").write_text(
                "// <auto-generated> by unity_type_names.py write from TypeNames/" + ns + ".txt:\n"
                "// the names of Unity's public types the hand-written stubs do not declare, as empty\n"
                "// types, so that a clash with them fails here as in Unity. Compile check only. </auto-generated>\n"
                "#pragma warning disable CS1591\n"
                f"namespace {ns}\n{{\n" + "\n".join(body) + "\n}\n")
    strays = sorted(d for d in declared if d[0] in NAMESPACES and d not in listed and d not in from_test_framework)
    for ns, name, arity in strays:
        print(f"error: the stubs declare {ns}.{name} (arity {arity}), which Unity 2022.3 does not have", file=sys.stderr)
    if strays:
        sys.exit(1)


if __name__ == "__main__":
    if len(sys.argv) >= 3 and sys.argv[1] == "extract":
        extract(sys.argv[2], sys.argv[3] if len(sys.argv) > 3 else "2022.3")
    elif sys.argv[1:] == ["write"]:
        write()
    else:
        sys.exit(__doc__)
