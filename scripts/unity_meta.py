#!/usr/bin/env python3
"""Writes the Unity ``.meta`` files of the UPM package, with deterministic GUIDs.

    python3 scripts/unity_meta.py [--check] [PACKAGE_DIR]

Unity ignores a file or folder of a git-installed package that has no committed
``.meta``, and a GUID that changes between clones breaks every reference to the asset.
So each ``.meta`` is generated here, never by hand: the GUID is the md5 of
``"<package name>/<path relative to the package root>"`` (32 lowercase hex digits), the
same on every machine, so regenerating a deleted ``.meta`` restores the same GUID.

What Unity imports, and so what needs a ``.meta``: every file and folder under the
package root except hidden ones (name starts with ``.``), those whose name ends in ``~``
(``Samples~``, ``Documentation~``: never imported), ``cvs`` folders, ``*.tmp`` files, and
everything inside a skipped folder. The package root itself has none.

Importers, as Unity 2022.3 writes them for these kinds of asset:

* folders: ``folderAsset: yes`` + ``DefaultImporter``;
* ``.cs``: ``MonoImporter``; ``.asmdef``/``.asmref``: ``AssemblyDefinitionImporter`` /
  ``AssemblyDefinitionReferenceImporter``;
* ``package.json`` at the root: ``PackageManifestImporter``;
* text assets (``.md .txt .json .xml .bytes .csv .yaml .html .htm .fnt``):
  ``TextScriptImporter``;
* anything else, e.g. ``Generated/PROTO_SHA256`` (no extension, so not a text asset to
  Unity): ``DefaultImporter``.

Without ``--check`` it writes the missing ``.meta`` files and deletes orphans (a
``.meta`` whose asset is gone or is one Unity skips; ``.meta`` files inside skipped
folders such as ``Samples~`` are left alone). Existing
``.meta`` files are never rewritten, so a GUID Unity or a person chose survives.
With ``--check`` it changes nothing, lists what is missing or orphaned and exits 1 if
anything is. Standard library only.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import sys
from pathlib import Path
from typing import Dict, Iterator, List, Tuple

REPO = Path(__file__).resolve().parents[1]
DEFAULT_PACKAGE = REPO / "unity_client" / "com.protores.posing"

TEXT_ASSET_EXTENSIONS = {".md", ".txt", ".json", ".xml", ".bytes", ".csv", ".yaml", ".html", ".htm", ".fnt"}

# Unity writes "userData: " etc. with a trailing space; keep it so a file Unity touches
# stays byte-identical.
_TAIL = "  externalObjects: {{}}\n  userData: \n  assetBundleName: \n  assetBundleVariant: \n"
TEMPLATES = {
    "folder": "fileFormatVersion: 2\nguid: {guid}\nfolderAsset: yes\nDefaultImporter:\n" + _TAIL,
    "default": "fileFormatVersion: 2\nguid: {guid}\nDefaultImporter:\n" + _TAIL,
    "mono": ("fileFormatVersion: 2\nguid: {guid}\nMonoImporter:\n  externalObjects: {{}}\n"
             "  serializedVersion: 2\n  defaultReferences: []\n  executionOrder: 0\n"
             "  icon: {{instanceID: 0}}\n  userData: \n  assetBundleName: \n  assetBundleVariant: \n"),
    "asmdef": "fileFormatVersion: 2\nguid: {guid}\nAssemblyDefinitionImporter:\n" + _TAIL,
    "asmref": "fileFormatVersion: 2\nguid: {guid}\nAssemblyDefinitionReferenceImporter:\n" + _TAIL,
    "manifest": "fileFormatVersion: 2\nguid: {guid}\nPackageManifestImporter:\n" + _TAIL,
    "text": "fileFormatVersion: 2\nguid: {guid}\nTextScriptImporter:\n" + _TAIL,
}


def is_ignored_name(name: str, is_dir: bool) -> bool:
    """True for names Unity's asset database skips (and so never gives a .meta)."""
    if name.startswith(".") or name.endswith("~"):
        return True
    if is_dir and name.lower() == "cvs":
        return True
    return not is_dir and name.lower().endswith(".tmp")


def package_name(package: Path) -> str:
    return json.loads((package / "package.json").read_text(encoding="utf-8"))["name"]


def guid_for(name: str, relative: str) -> str:
    """The fixed GUID of an asset: md5 of "<package name>/<posix relative path>"."""
    return hashlib.md5(f"{name}/{relative}".encode("utf-8")).hexdigest()


def importer_for(path: Path, package: Path) -> str:
    if path.is_dir():
        return "folder"
    suffix = path.suffix.lower()
    if suffix == ".cs":
        return "mono"
    if suffix == ".asmdef":
        return "asmdef"
    if suffix == ".asmref":
        return "asmref"
    if path.parent == package and path.name == "package.json":
        return "manifest"
    if suffix in TEXT_ASSET_EXTENSIONS:
        return "text"
    return "default"


def meta_text(path: Path, package: Path, name: str) -> str:
    relative = path.relative_to(package).as_posix()
    return TEMPLATES[importer_for(path, package)].format(guid=guid_for(name, relative))


def assets(package: Path) -> Iterator[Path]:
    """Every file and folder Unity imports from the package (not .meta files), sorted."""
    def walk(folder: Path) -> Iterator[Path]:
        for entry in sorted(folder.iterdir()):
            if entry.name.endswith(".meta") and entry.is_file():
                continue
            if is_ignored_name(entry.name, entry.is_dir()):
                continue
            yield entry
            if entry.is_dir():
                yield from walk(entry)
    yield from walk(package)


def all_metas(package: Path) -> Iterator[Path]:
    """Every .meta file where Unity imports: not inside skipped folders (a sample in
    ``Samples~`` may carry its own .meta files so its scene keeps its references when
    imported; those are left alone)."""
    def walk(folder: Path) -> Iterator[Path]:
        for entry in sorted(folder.iterdir()):
            if entry.is_dir():
                if not is_ignored_name(entry.name, True):
                    yield from walk(entry)
            elif entry.name.endswith(".meta") and not entry.name.startswith("."):
                yield entry
    return walk(package)


def scan(package: Path) -> Tuple[List[Path], List[Path]]:
    """(assets missing a .meta, orphan .meta files). An orphan is a .meta whose asset
    does not exist or is one Unity would not import (hidden, ``~`` folder, ...)."""
    wanted: Dict[Path, Path] = {Path(str(a) + ".meta"): a for a in assets(package)}
    missing = [a for m, a in wanted.items() if not m.is_file()]
    orphans = [m for m in all_metas(package) if m not in wanted]
    return missing, orphans


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("package", nargs="?", type=Path, default=DEFAULT_PACKAGE,
                        help=f"package root (default {DEFAULT_PACKAGE.relative_to(REPO)})")
    parser.add_argument("--check", action="store_true",
                        help="change nothing; list missing and orphan .meta files, exit 1 if any")
    args = parser.parse_args(argv)
    package = args.package.resolve()
    if not (package / "package.json").is_file():
        parser.error(f"{package} has no package.json")
    name = package_name(package)
    missing, orphans = scan(package)
    if args.check:
        for asset in missing:
            print(f"missing .meta: {asset.relative_to(package).as_posix()}")
        for meta in orphans:
            print(f"orphan .meta: {meta.relative_to(package).as_posix()}")
        if missing or orphans:
            print(f"{len(missing)} missing, {len(orphans)} orphan: run scripts/unity_meta.py", file=sys.stderr)
            return 1
        return 0
    for asset in missing:
        Path(str(asset) + ".meta").write_text(meta_text(asset, package, name), encoding="utf-8", newline="\n")
        print(f"wrote {asset.relative_to(package).as_posix()}.meta")
    for meta in orphans:
        meta.unlink()
        print(f"removed orphan {meta.relative_to(package).as_posix()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
