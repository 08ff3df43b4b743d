"""No circle of imports anywhere in the runtime or the training package.

The graph is read from source (:mod:`import_graph`): module-level and function-level
imports alike, relative ones resolved, ``importlib.import_module("…")`` included, so a
circle broken by importing inside a function or by name still counts.
"""
from __future__ import annotations

import textwrap

from import_graph import describe, find_cycles, import_edges, module_files
from service_support import REPO

PACKAGES = (REPO / "server" / "protores", REPO / "training" / "protores_training")
def test_no_import_cycle_in_server_or_training():
    modules = module_files(PACKAGES)
    assert "protores.cli" in modules and "protores_training.train" in modules  # it reads the real tree
    cycles = find_cycles(import_edges(modules))
    assert cycles == [], "import circles:\n" + "\n".join(describe(circle, REPO) for circle in cycles)


def _write(root, files):
    for name, text in files.items():
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(textwrap.dedent(text))


def test_every_kind_of_import_closes_a_circle(tmp_path):
    # One package per way today's circles were written: a function-level relative import,
    # a name imported from a sibling package's module, importlib by name, ``from . import``.
    _write(tmp_path, {
        "pkg/__init__.py": "",
        "pkg/a.py": "def later():\n    from .b import thing\n",
        "pkg/b.py": "from .a import later\nthing = 1\n",
        "pkg/model.py": "import importlib\ndef find():\n    importlib.import_module('pkg.nets')\n",
        "pkg/nets/__init__.py": "from ..model import find\n",
        "pkg/c.py": "def lazy():\n    from . import d\n",
        "pkg/d.py": "import pkg.c\n",
        "pkg/e.py": "from pkg import f\n",
        "pkg/f.py": "x = 1\n",
    })
    cycles = find_cycles(import_edges(module_files([tmp_path / "pkg"])))
    described = [describe(circle, tmp_path) for circle in cycles]
    assert described == [
        "pkg.a (pkg/a.py:2) -> pkg.b (pkg/b.py:1) -> pkg.a",
        "pkg.c (pkg/c.py:2) -> pkg.d (pkg/d.py:1) -> pkg.c",
        "pkg.model (pkg/model.py:3) -> pkg.nets (pkg/nets/__init__.py:1) -> pkg.model",
    ]
