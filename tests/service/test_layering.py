"""The runtime (``server/protores``) stands alone: it never imports the training package,
and it serves and solves with only its required dependencies.

"Only its required dependencies" is checked in subprocesses where ``protores_training``
and the optional extras (health, reflection, tqdm, matplotlib) are made unimportable by
``runtime_only`` (a ``sys.meta_path`` blocker that also records every refused import, so
an attempt that the runtime caught and ignored still fails the test).
"""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

import runtime_only
from protores.cli import TRAINING_COMMANDS, available_commands
from protores.client import PoseClient
from protores.effectors import LOOK_AT, POSITION, Effector, EffectorBatch
from protores.rotations import quaternion_to_matrix
from protores.solver import Solver
from service_support import REPO, ServerProcess, shipped_checkpoint

RUNTIME = REPO / "server" / "protores"
TRAINING_PACKAGE = "protores_training"
BLOCKED = runtime_only.TRAINING + runtime_only.EXTRAS


def _runtime_modules():
    """Dotted names of every module file under ``server/protores``."""
    names = []
    for path in sorted(RUNTIME.rglob("*.py")):
        parts = path.relative_to(RUNTIME.parent).with_suffix("").parts
        names.append(".".join(parts[:-1] if parts[-1] == "__init__" else parts))
    return names


def _blocked_python(code: str, record: Path) -> subprocess.CompletedProcess:
    """Run ``code`` after blocking :data:`BLOCKED`; refused imports go to ``record``."""
    prelude = (f"import sys; sys.path.insert(0, {str(REPO / 'tests')!r}); import runtime_only; "
               f"runtime_only.block({BLOCKED!r}, {str(record)!r})\n")
    return subprocess.run([sys.executable, "-c", prelude + code], capture_output=True, text=True,
                          cwd=str(REPO), timeout=300)


def _refused(record: Path):
    return record.read_text().split() if record.exists() else []


def _training_attempts(record: Path):
    """Refused imports of the training package (torch and grpc probe the extras themselves)."""
    return [name for name in _refused(record) if name.split(".")[0] == TRAINING_PACKAGE]


@pytest.mark.service
def test_no_runtime_module_names_the_training_package():
    # Text, not just import statements: importlib.import_module("...") and entry strings count.
    offenders = [str(path.relative_to(REPO)) for path in sorted(RUNTIME.rglob("*.py"))
                 if TRAINING_PACKAGE in path.read_text(encoding="utf-8")]
    assert offenders == []


@pytest.mark.service
def test_every_runtime_module_and_network_loads_without_training_or_extras(tmp_path):
    record = tmp_path / "refused.txt"
    code = (
        "import importlib, json\n"
        f"names = {_runtime_modules()!r}\n"
        "for name in names:\n"
        "    importlib.import_module(name)\n"
        "from protores.networks import find_architecture\n"
        "found = {a: getattr(find_architecture(a), '__name__', None) for a in ('protores', 'transformer', 'masked_fcr')}\n"
        "print(json.dumps({'imported': len(names), 'architectures': found}))\n"
    )
    done = _blocked_python(code, record)
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout.splitlines()[-1])
    assert report["imported"] == len(_runtime_modules()) > 20
    assert report["architectures"] == {"protores": "ProtoRes", "transformer": "EffectorTransformer",
                                       "masked_fcr": "MaskedFCR"}
    assert _training_attempts(record) == []  # not even a caught attempt


@pytest.mark.service
def test_training_commands_say_they_need_the_training_package(tmp_path):
    record = tmp_path / "refused.txt"
    code = ("from protores.cli import main\n"
            "codes = [main(['train', '--arch', 'transformer']), main(['eval', '--help']), main([])]\n"
            "print('CODES', codes)\n")
    done = _blocked_python(code, record)
    assert done.returncode == 0, done.stderr
    assert "CODES [2, 2, 0]" in done.stdout
    assert "protores train: error: this command comes with the training package" in done.stderr
    assert "protores eval: error: this command comes with the training package" in done.stderr
    # The listing still shows the runtime's commands and says where the others come from.
    assert "  serve " in done.stdout and "need the training package" in done.stdout


@pytest.mark.service
def test_render_without_matplotlib_names_the_missing_package(tmp_path):
    code = (f"from protores.cli import main\n"
            f"print('CODE', main(['render', {str(tmp_path / 'pose.json')!r}, '-o', {str(tmp_path / 'p.png')!r}]))\n")
    done = _blocked_python(code, tmp_path / "refused.txt")
    assert done.returncode == 0, done.stderr
    assert "CODE 2" in done.stdout
    assert ("protores render: error: this needs the Python package 'matplotlib', which is not installed "
            "(install 'protores[render]' or 'protores[train]')") in done.stderr


@pytest.mark.service
def test_serves_and_solves_without_training_or_extras(tmp_path):
    record = tmp_path / "refused.txt"
    server = ServerProcess(["--port", "0", "--threads", "1", "--checkpoint", str(shipped_checkpoint())],
                           launcher=runtime_only.launcher(BLOCKED),
                           env={runtime_only.RECORD_ENV: str(record)})
    try:
        solver = Solver.load(shipped_checkpoint())
        names = solver.skeleton.names
        hand, head = names.index("lHand"), names.index("head")
        effectors = [Effector(hand, POSITION, position=(0.3, 1.2, 0.2)),
                     Effector(head, LOOK_AT, target=(0.0, 1.6, 2.0), direction=(0.0, 0.0, 1.0))]
        with PoseClient(server.address) as client:
            assert client.skeleton == solver.skeleton
            pose = client.solve(effectors, return_global=True)
        expected = solver.solve(EffectorBatch.from_effectors([effectors]))
        got = quaternion_to_matrix(torch.from_numpy(pose.local_rotations).double())
        np.testing.assert_allclose(got.numpy(), quaternion_to_matrix(expected.local_rotations[0].double()).numpy(),
                                   atol=1e-4)
        np.testing.assert_allclose(pose.global_positions, expected.global_positions[0].numpy(), atol=1e-4)
    finally:
        assert server.stop() == 0
    assert "starting without health checking" in server.stderr_text()
    refused = _refused(record)
    # It looked for the optional services (so the blocker was in force) and never for training.
    assert "grpc_health.v1" in refused or "grpc_health" in refused
    assert _training_attempts(record) == []


# Not a service test: it is about the training package being installed (skipped where it
# is not, as in runtime-only runs).
def test_the_training_package_registers_its_commands_through_the_entry_point_group():
    pytest.importorskip(TRAINING_PACKAGE, reason="the training package is not installed")
    commands = available_commands()
    assert list(commands) == ["data", "train", "evalset", "eval", "serve", "solve", "render"], (
        "the protores.commands entry points are missing: re-run 'pip install -e .' for this checkout")
    assert {name: commands[name].module for name in TRAINING_COMMANDS} == {
        "data": "protores_training.data_cli", "train": "protores_training.train",
        "evalset": "protores_training.eval_set_cli", "eval": "protores_training.evaluate"}
