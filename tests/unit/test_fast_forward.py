"""The traced serving forward (protores.fast_forward) against the eager one.

The service-marked tests need only the runtime (they also run on Debian 12's packages).
"""
from __future__ import annotations

import logging

import pytest
import torch

from protores.checkpoint import DEFAULT_CHECKPOINT
from protores.cpu_threads import set_cpu_threads
from protores.effectors import LOOK_AT, POSITION, ROTATION, EffectorBatch
from protores.fast_forward import FastForward, _OneDnnLinear, _with_linears, eager_pose, pose_difference
from protores.networks import ProtoRes
from protores.rotations import quaternion_to_matrix
from protores.solver import Solver

pytestmark = pytest.mark.service


@pytest.fixture(scope="module")
def traced():
    set_cpu_threads(1)
    return Solver.load(DEFAULT_CHECKPOINT, jit=True)


@pytest.fixture(scope="module")
def eager(traced):
    return Solver(traced.model, traced.metadata, traced.model_id, jit=False)


@pytest.fixture(scope="module")
def eager_onednn(traced):
    """The eager forward with oneDNN linear layers: what the large-batch graph traces."""
    return Solver(_with_linears(traced.model, _OneDnnLinear), traced.metadata, traced.model_id, jit=False)


def random_batch(b: int, n: int, types=None, seed: int = 0) -> EffectorBatch:
    """``b`` requests of ``n`` effectors of random joints, types, targets and weights."""
    g = torch.Generator().manual_seed(seed + 1000 * b + n)
    kinds = torch.randint(0, 3, (b, n), generator=g) if types is None else torch.full((b, n), types)
    data = torch.randn(b, n, 6, generator=g)
    data[..., 1] += 1.0  # targets around chest height
    return EffectorBatch(torch.randint(0, 19, (b, n), generator=g), kinds, data,
                         torch.rand(b, n, generator=g) * 0.05, torch.rand(b, n, generator=g) + 0.1)


def assert_same_answer(a, b, atol=1e-5):
    torch.testing.assert_close(a.root_positions, b.root_positions, atol=atol, rtol=0)
    torch.testing.assert_close(a.global_positions, b.global_positions, atol=atol, rtol=0)
    for qa, qb in ((a.local_rotations, b.local_rotations), (a.global_rotations, b.global_rotations)):
        torch.testing.assert_close(quaternion_to_matrix(qa), quaternion_to_matrix(qb), atol=atol, rtol=0)
        assert bool((qa[..., 3] >= 0).all()) and bool((qb[..., 3] >= 0).all())


@pytest.mark.parametrize("batch_size", [1, 2, 7, 64])
@pytest.mark.parametrize("count", [1, 3, 16, 64])
def test_traced_and_eager_solves_agree(traced, eager, eager_onednn, batch_size, count):
    batch = random_batch(batch_size, count)
    for _ in range(2):  # the first solve of a shape checks it, the second runs the graph alone
        fast = traced.solve(batch)
    assert traced.forward.uses_graph_for(batch_size, count)
    # The trace is exact: it matches the eager code it was traced from ...
    onednn = traced.forward.uses_onednn_for(batch_size)
    one_pose = batch_size == 1 and traced.forward.uses_one_pose_graph()
    reference = Solver(traced.forward._one_pose_module.model, {}, "one-pose", jit=False) if one_pose else (
        eager_onednn if onednn else eager)
    assert_same_answer(fast, reference.solve(batch))
    # ... and oneDNN's products (and the one-pose graph's matrix-vector products) differ
    # from the BLAS's matrix products by float32 rounding only.
    assert_same_answer(fast, eager.solve(batch), atol=1e-4)


@pytest.mark.parametrize("kind", [POSITION, ROTATION, LOOK_AT])
def test_traced_and_eager_agree_for_each_effector_type(traced, eager, kind):
    batch = random_batch(3, 5, types=kind)
    traced.solve(batch)
    assert traced.forward.uses_graph_for(3, 5)
    tolerance = 1e-4 if traced.forward.uses_onednn_for(3) else 1e-5  # oneDNN rounds otherwise
    assert_same_answer(traced.solve(batch), eager.solve(batch), atol=tolerance)


def test_traced_and_eager_agree_with_refinement(traced, eager):
    batch = random_batch(2, 4)
    traced.solve(batch, refine_iterations=3)
    assert_same_answer(traced.solve(batch, refine_iterations=3), eager.solve(batch, refine_iterations=3), atol=1e-4)


def test_onednn_graph_is_used_only_where_calibration_found_it_faster(traced):
    forward = traced.forward
    forward.prepare()
    if forward._onednn_from is None:  # a BLAS that is never slower (torch with MKL)
        assert not forward.uses_onednn_for(64)
    else:
        assert not forward.uses_onednn_for(forward._onednn_from - 1) and forward.uses_onednn_for(64)
        assert "oneDNN linears from batch" in forward.describe()


def test_batched_requests_get_the_answer_they_get_alone(traced):
    """Requests of different sizes padded into one batch (weight-0 rows) answer as alone
    (to float32 rounding: a batch of 3 may run on the oneDNN graph, one alone does not)."""
    parts = [random_batch(1, n, seed=7) for n in (1, 5, 12)]
    together = traced.solve(EffectorBatch.concatenate(parts))
    for i, part in enumerate(parts):
        alone = traced.solve(part)
        torch.testing.assert_close(together.global_positions[i:i + 1], alone.global_positions, atol=1e-4, rtol=0)
        torch.testing.assert_close(together.root_positions[i:i + 1], alone.root_positions, atol=1e-4, rtol=0)


def test_fast_path_is_on_by_default_and_off_by_option_or_environment(traced, monkeypatch):
    assert traced.forward.enabled and traced.forward.describe().startswith("traced")
    assert not Solver(traced.model, {}, "x", jit=False).forward.enabled
    monkeypatch.setenv("PROTORES_NO_JIT", "1")
    off = Solver(traced.model, {}, "x")
    assert not off.forward.enabled and off.forward.describe() == "eager"
    monkeypatch.setenv("PROTORES_NO_JIT", "0")
    assert Solver(traced.model, {}, "x").forward.enabled


class _Untraceable(ProtoRes):
    """A ProtoRes whose forward refuses to be traced (stands for any tracing failure)."""

    def forward(self, effectors):
        if torch.jit.is_tracing():
            raise RuntimeError("this forward cannot be traced")
        return super().forward(effectors)


def test_a_forward_that_cannot_be_traced_falls_back_to_eager(traced, eager, caplog):
    model = _Untraceable(traced.model.config, traced.skeleton)
    model.load_state_dict(traced.model.state_dict())
    solver = Solver(model, {}, "untraceable", jit=True)
    batch = random_batch(2, 3)
    with caplog.at_level(logging.WARNING, logger="protores.fast_forward"):
        result = solver.solve(batch)
    assert solver.forward.describe() == "eager" and not solver.forward.uses_graph_for(2, 3)
    assert "tracing the forward pass failed" in caplog.text
    assert_same_answer(result, eager.solve(batch))


def test_architectures_that_do_not_opt_in_run_eagerly(traced):
    class NotDeclared(torch.nn.Module):
        pass

    assert not FastForward(NotDeclared(), enabled=True).enabled


def test_pose_difference_ignores_the_sign_of_quaternions(traced):
    batch = random_batch(1, 2)
    with torch.inference_mode():
        pose = eager_pose(traced.model, batch)
    flipped = pose._replace(local_quaternions=-pose.local_quaternions)
    assert pose_difference(pose, flipped) == 0.0
    moved = pose._replace(root_positions=pose.root_positions + 1e-3)
    assert pose_difference(pose, moved) == pytest.approx(1e-3, rel=1e-3)


def test_solve_seconds_covers_the_whole_solve(traced):
    import time

    batch = random_batch(1, 3)
    start = time.perf_counter()
    result = traced.solve(batch, refine_iterations=2)
    elapsed = time.perf_counter() - start
    assert 0 < result.solve_seconds <= elapsed


def test_only_batches_made_wholly_of_validated_requests_skip_the_check(traced):
    import dataclasses

    from protores.errors import ProtoresError

    checked = dataclasses.replace(random_batch(1, 2), validated=True)
    unchecked = random_batch(1, 3)
    assert EffectorBatch.concatenate([checked, checked]).validated
    assert not EffectorBatch.concatenate([checked, unchecked]).validated
    assert checked.to(None, torch.float64).validated
    bad = random_batch(1, 2)
    bad.joint_ids[0, 1] = 99  # an unvalidated batch is still checked
    with pytest.raises(ProtoresError, match="joint id 99 is out of range"):
        traced.solve(bad)


def test_the_first_request_of_a_shape_gets_the_same_bytes_as_later_ones():
    # The first batch of a shape is checked against eager; its answer must still be the
    # graph's, or two clients sending one request would see answers a few ulps apart.
    solver = Solver.load(DEFAULT_CHECKPOINT, jit=True)
    batch = random_batch(1, 5, seed=7)
    first, second = solver.solve(batch, refine_iterations=0), solver.solve(batch, refine_iterations=0)
    assert solver.forward.uses_graph_for(1, 5)
    for name in ("root_positions", "local_rotations", "global_positions", "global_rotations"):
        assert torch.equal(getattr(first, name), getattr(second, name)), name


def _graph_operations(graph) -> int:
    """Tensor operations in a traced graph (constants and list plumbing not counted)."""
    return sum(1 for node in graph.graph.nodes() if node.kind().startswith("aten::"))


def test_a_lone_request_runs_on_the_one_pose_graph_with_fewer_operations(traced, eager):
    forward = traced.forward
    forward.prepare()
    if not forward.uses_one_pose_graph():  # start-up timing found it no faster on this machine
        pytest.skip("the one-pose graph was not faster here at start-up")
    assert "a one-pose graph" in forward.describe()
    # its one-row layers (the decoders') are matrix-vector products, the encoder's stay linear
    layers = {name: m.one_row for name, m in forward._one_pose_module.named_modules() if hasattr(m, "one_row")}
    assert layers and all(layers[n] for n in layers if ".gpd." in n or ".ikd." in n)
    assert not any(layers[n] for n in layers if ".encoder." in n)
    assert _graph_operations(forward._one_pose_graph) < 0.85 * _graph_operations(forward._graph)
    # exact against the eager module it was traced from; matrix-vector products sum in
    # another order than matrix products, so against the plain eager forward to rounding
    reference = Solver(forward._one_pose_module.model, {}, "one-pose", jit=False)
    for count in (1, 2, 9):
        batch = random_batch(1, count, seed=3)
        traced.solve(batch)
        assert traced.forward.uses_graph_for(1, count)
        assert_same_answer(traced.solve(batch), reference.solve(batch))
        assert_same_answer(traced.solve(batch), eager.solve(batch), atol=1e-4)


def test_without_the_one_pose_graph_batch_1_runs_on_the_general_graph(traced):
    forward = FastForward(traced.model, enabled=True, one_pose_graph=False)
    forward.prepare()
    assert not forward.uses_one_pose_graph() and "one-pose" not in forward.describe()


def test_an_effector_batch_already_on_the_device_and_dtype_is_not_copied():
    batch = random_batch(1, 3)
    assert batch.to("cpu", torch.float32) is batch and batch.to(None) is batch
    wider = batch.to("cpu", torch.float64)
    assert wider is not batch and wider.data.dtype == torch.float64 and wider.joint_ids.dtype == torch.int64
    assert torch.equal(wider.data.float(), batch.data)
