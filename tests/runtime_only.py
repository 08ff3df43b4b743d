"""Python as a runtime-only install would see it: chosen top-level packages unimportable.

A ``sys.meta_path`` finder refuses ``protores_training`` (and, when asked, the optional
extras), so an import of them fails exactly as it would where they are not installed.
Every refused name can be appended to a file, so a test also sees attempts that the code
under test caught and ignored.

Two uses:

* a pytest plugin: ``PYTHONPATH=tests python -m pytest -p runtime_only ...`` runs the suite
  with the training package unimportable (``.ci/debian12.sh service`` does this for the
  service tests). The whole default suite passes this way too: the runtime's tests read
  their real poses from the committed fixtures in ``tests/data`` (conftest's ``cmu_clip``,
  ``bandai_clip``), the training package's tests import it at the top and are left out,
  and the few tests about the training package's presence skip;
* :func:`launcher` gives ``python`` arguments that block and then run ``protores``, for
  subprocesses (``tests/service/test_layering.py``).
"""
from __future__ import annotations

import ast
import os
import sys
from importlib.abc import MetaPathFinder
from pathlib import Path
from typing import Iterable, List, Optional, Sequence

TRAINING = ("protores_training",)
# The extras of pyproject.toml's [project.optional-dependencies] that the runtime may use.
EXTRAS = ("tqdm", "matplotlib", "grpc_health", "grpc_reflection")
# Where refused names go (one a line) when set.
RECORD_ENV = "PROTORES_BLOCKED_IMPORTS_RECORD"


class ImportBlocker(MetaPathFinder):
    """Refuses ``names`` and their submodules; records refusals in ``record`` if given."""

    def __init__(self, names: Iterable[str], record: Optional[str] = None):
        self.names = frozenset(names)
        self.record = record

    def find_spec(self, fullname, path=None, target=None):
        if fullname.split(".")[0] not in self.names:
            return None
        if self.record:
            with open(self.record, "a", encoding="utf-8") as out:
                out.write(fullname + "\n")
        raise ModuleNotFoundError(f"No module named {fullname!r} (blocked: runtime-only run)", name=fullname)


def block(names: Iterable[str], record: Optional[str] = None) -> ImportBlocker:
    """Make ``names`` unimportable in this process (forgetting any already imported)."""
    names = frozenset(names)
    for loaded in [m for m in sys.modules if m.split(".")[0] in names]:
        del sys.modules[loaded]
    blocker = ImportBlocker(names, record)
    sys.meta_path.insert(0, blocker)
    return blocker


def launcher(names: Sequence[str]) -> List[str]:
    """``python`` arguments that block ``names`` (recording to ``$PROTORES_BLOCKED_IMPORTS_RECORD``)
    and run ``protores`` with the remaining command-line arguments."""
    code = (
        "import os, sys; sys.path.insert(0, {tests!r}); import runtime_only; "
        "runtime_only.block({names!r}, os.environ.get({env!r})); "
        "from protores.cli import main; sys.exit(main(sys.argv[1:]))"
    ).format(tests=str(Path(__file__).resolve().parent), names=tuple(names), env=RECORD_ENV)
    return ["-c", code]


def _imports_at_top_level(path: Path, names: frozenset) -> bool:
    """Whether module ``path`` imports one of ``names`` in its own body (not in a function)."""
    tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
    for node in tree.body:
        if isinstance(node, ast.Import):
            found = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found = [node.module]
        else:
            continue
        if any(name.split(".")[0] in names for name in found):
            return True
    return False


def pytest_configure(config) -> None:
    block(TRAINING, os.environ.get(RECORD_ENV))


def pytest_ignore_collect(collection_path, config):
    """Test modules of the training package (they import it at the top) are not collected;
    any other test that reaches for it fails, which is the point of this run."""
    path = Path(collection_path)
    if path.suffix == ".py" and path.name.startswith("test_"):
        return True if _imports_at_top_level(path, frozenset(TRAINING)) else None
    return None
