"""The one JSON file reader: each failure names the file, and the line where there is one."""
from __future__ import annotations

import pytest

from protores.errors import ProtoresError
from protores.jsonfile import read_json
from protores.skeleton import Skeleton, SkeletonError


def test_reads_a_good_file(tmp_path):
    path = tmp_path / "ok.json"
    path.write_text('{"a": [1, 2.5, "x"]}')
    assert read_json(path) == {"a": [1, 2.5, "x"]}


def test_each_failure_names_the_file(tmp_path):
    broken = tmp_path / "broken.json"
    broken.write_text('{\n  "a": 1,\n  "b": }\n')
    with pytest.raises(ProtoresError, match=r"broken\.json: line 3 column 8: not valid JSON"):
        read_json(broken)
    binary = tmp_path / "binary.json"
    binary.write_bytes(b'{"a": "\xff"}')
    with pytest.raises(ProtoresError, match=r"binary\.json: not UTF-8 text"):
        read_json(binary)
    with pytest.raises(ProtoresError, match=r"absent\.json: cannot read joint config \(No such file"):
        read_json(tmp_path / "absent.json", "joint config")
    with pytest.raises(ProtoresError, match=r"absent\.json: missing \(run the builder\)"):
        read_json(tmp_path / "absent.json", missing_hint="run the builder")


def test_skeleton_files_raise_skeleton_errors(tmp_path):
    path = tmp_path / "skeleton.json"
    path.write_text("[1, 2")
    with pytest.raises(SkeletonError, match=r"skeleton\.json: line 1 column 6: not valid JSON"):
        Skeleton.load(path)
