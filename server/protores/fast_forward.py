"""The serving forward pass as a traced TorchScript graph, with the eager code as fallback.

At batch 1 a solve is a few hundred small torch operations, and what they cost is
Python dispatch rather than arithmetic. :class:`FastForward` records the network and
both quaternion conversions once with ``torch.jit.trace``, then ``torch.jit.freeze``
(weights become constants) and ``torch.jit.optimize_for_inference``, and runs that
graph instead (``benchmarks/bench_solve_speed.py`` measures both side by side).

Shapes: ``torch.jit.trace`` records tensor sizes as graph operations, and this
forward branches on shapes only where the batch has 2,048 poses or more (the forward
kinematics' large-batch layout), so **one** trace serves every batch of 1–64 requests
with 1–64 effectors. Nothing is padded. Each new ``(B, N)`` is nonetheless checked once
against the eager forward on the first real batch of that shape before the graph is
trusted with it (a shape that disagreed stays eager). Measured on the shipped model: the
one graph runs as fast as graphs traced for each shape, where one graph per shape
bucket would cost 5–7 MB and 0.1–0.5 s each (49 buckets: about 0.3 GB, seconds of
tracing).

Matrix products: Debian's torch 1.13 is built with a generic BLAS whose ``addmm`` is
about 10x slower than oneDNN's for the encoder's and decoders' products from a few
rows up (and faster for one row). On a CPU with oneDNN a second graph is therefore
traced whose linear layers run through ``torch._C._nn.mkldnn_linear``, and a short
calibration at start-up (the two graphs timed on batches of 2, 4, ... 64) picks the batch
size from which it is used; on builds where it is never faster (a torch with MKL) it is
dropped. Each graph is checked per shape against the eager module it was traced from
(to 1e-5); oneDNN sums its products in another order than the BLAS does, so its answers
differ from the BLAS graph's by float32 rounding, up to about 1e-5 (tested to 1e-4).

One pose: a lone request (batch 1, the interactive case) has a graph of its own,
traced at batch 1 from a copy of the model whose linear layers that see one row
(the decoders': one row per pose) are matrix-vector products (``addmv``: one call
where OpenBLAS's ``mm`` plus the bias ``add`` are two, and the cheaper kernel for one row), with the
forward kinematics by pointer doubling (which :func:`protores.kinematics.forward_kinematics`
picks for one pose: 3 batched products instead of 3 calls per joint). It is kept only
if it is faster than the general graph at start-up (timed on a five-effector request).

Fallbacks: the eager path runs when the fast path is turned off (``jit=False`` or the
environment variable ``PROTORES_NO_JIT=1``), when the architecture does not declare
itself traceable (a class attribute ``traceable = True``; tracing silently freezes
data-dependent branches, so only architectures known to have none opt in), for shapes
beyond 64 × 64, and when tracing fails or the graph disagrees with the eager forward
(logged once).
"""
from __future__ import annotations

import copy
import logging
import os
import threading
import time
import warnings
from typing import Dict, NamedTuple, Optional, Tuple

import torch
from torch import nn

from .effectors import EffectorBatch
from .rotations import matrix_to_quaternion

__all__ = ["PoseTensors", "FastForward", "eager_pose", "pose_difference", "jit_disabled_by_env",
           "MAX_TRACED_BATCH", "MAX_TRACED_EFFECTORS"]

log = logging.getLogger("protores.fast_forward")

# The largest batch and effector count run traced (the service's limits); beyond them the
# forward kinematics may take its other, large-batch branch, so they run eagerly.
MAX_TRACED_BATCH = 64
MAX_TRACED_EFFECTORS = 64
_FIELDS = ("joint_ids", "types", "data", "tolerances", "weights")


class PoseTensors(NamedTuple):
    """One forward pass: matrices for refinement, quaternions for the answer."""

    root_positions: torch.Tensor  # (B, 3)
    local_matrices: torch.Tensor  # (B, J, 3, 3)
    global_positions: torch.Tensor  # (B, J, 3)
    global_matrices: torch.Tensor  # (B, J, 3, 3)
    local_quaternions: torch.Tensor  # (B, J, 4)
    global_quaternions: torch.Tensor  # (B, J, 4)


def jit_disabled_by_env() -> bool:
    """``PROTORES_NO_JIT`` set to anything but ``""``/``0`` turns the fast path off."""
    return os.environ.get("PROTORES_NO_JIT", "").strip() not in ("", "0")


class _PoseGraph(nn.Module):
    """The forward pass on plain tensors (what tracing needs): model, then conversions."""

    def __init__(self, model: nn.Module):
        super().__init__()
        self.model = model

    def forward(self, joint_ids, types, data, tolerances, weights) -> Tuple[torch.Tensor, ...]:
        out = self.model(EffectorBatch(joint_ids, types, data, tolerances, weights))
        # Both conversions in one call: at batch 1 the cost is the count of operations.
        joints = out.local_rotations.shape[-3]
        quaternions = matrix_to_quaternion(torch.cat((out.local_rotations, out.global_rotations), dim=-3))
        return (out.root_positions, out.local_rotations, out.global_positions, out.global_rotations,
                quaternions[..., :joints, :], quaternions[..., joints:, :])


def _inputs(batch: EffectorBatch) -> Tuple[torch.Tensor, ...]:
    return tuple(getattr(batch, name) for name in _FIELDS)


def eager_pose(model: nn.Module, batch: EffectorBatch) -> PoseTensors:
    """The reference forward pass (no tracing); call under ``torch.inference_mode``."""
    return PoseTensors(*_PoseGraph(model)(*_inputs(batch)))


def pose_difference(a: PoseTensors, b: PoseTensors) -> float:
    """Largest element difference of two forward passes, beyond float32 rounding.

    Quaternions compare up to sign (``q`` and ``-q`` are one rotation; ``w`` near 0 may
    round either way), everything else element by element, relative to 1 or the value.
    """
    worst = 0.0
    for name, x, y in zip(PoseTensors._fields, a, b):
        if not x.numel():
            continue
        error = (x - y).abs()
        if name.endswith("quaternions"):
            error = torch.minimum(error.sum(-1), (x + y).abs().sum(-1))
            x = x.norm(dim=-1)
        worst = max(worst, float((error / x.abs().clamp_min(1.0)).max()))
    return worst


# The graph must match the eager forward to this (relative, float32) on each new shape.
AGREEMENT = 1e-5


def _tracing_batch(num_joints: int, device) -> EffectorBatch:
    """A fixed 2 x 3 batch of every effector type (sizes other than 1, so no size-1 case
    can be mistaken for a constant); only shapes matter for the trace itself."""
    joint_ids = torch.tensor([[0, 1 % num_joints, 2 % num_joints], [3 % num_joints, 0, 1 % num_joints]])
    types = torch.tensor([[0, 1, 2], [2, 0, 1]])
    data = torch.tensor([0.1, 1.0, 0.2, 0.0, 0.0, 1.0]).repeat(2, 3, 1)
    return EffectorBatch(joint_ids.to(device), types.to(device), data.to(device),
                         torch.full((2, 3), 0.01, device=device), torch.ones(2, 3, device=device))


class _OneDnnLinear(nn.Module):
    """``nn.Linear`` through oneDNN (dense in, dense out), for the generic-BLAS builds."""

    def __init__(self, linear: nn.Linear):
        super().__init__()
        self.register_buffer("weight", linear.weight.detach().clone().to_mkldnn())
        self.register_buffer("bias", linear.bias.detach().clone().to_mkldnn())
        self.out_features = int(linear.out_features)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        flat = x.reshape(-1, x.shape[-1]).contiguous()
        y = torch._C._nn.mkldnn_linear(flat.to_mkldnn(), self.weight, self.bias).to_dense()
        return y.reshape(x.shape[:-1] + (self.out_features,))


def _with_linears(model: nn.Module, layer: type) -> nn.Module:
    """A copy of ``model`` whose ``nn.Linear`` layers (with a bias) are ``layer(linear)``
    (:class:`_OneDnnLinear` or :class:`_OneRowLinear`)."""
    model = copy.deepcopy(model)
    for parent in list(model.modules()):
        for name, child in list(parent.named_children()):
            if type(child) is nn.Linear and child.bias is not None:
                setattr(parent, name, layer(child))
    return model.eval()


class _OneRowLinear(nn.Module):
    """``nn.Linear`` for the one-pose graph: a matrix-vector product (``addmv``) for a
    layer whose input is one row, the linear layer itself for the others.

    Which of the two a layer is gets decided on its first call — the trace, at batch 1 —
    and kept, so the eager module checked against the graph computes exactly what the
    graph does: the decoders see one row per pose, the encoder one per effector. A
    one-row layer takes and returns a vector ``(features,)``: the reshapes around each
    product would be a third of the graph's operations.
    """

    def __init__(self, linear: nn.Linear):
        super().__init__()
        self.register_buffer("weight", linear.weight.detach().clone())
        self.register_buffer("bias", linear.bias.detach().clone())
        self.in_features = int(linear.in_features)
        self.one_row: Optional[bool] = None

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if self.one_row is None:
            self.one_row = x.numel() == self.in_features
        if not self.one_row:
            return nn.functional.linear(x, self.weight, self.bias)
        return torch.addmv(self.bias, self.weight, x if x.dim() == 1 else x.reshape(-1))


def _calibration_batch(num_joints: int, device, b: int) -> EffectorBatch:
    """``b`` requests of 5 effectors of mixed types (what a five-point request costs)."""
    joint_ids = (torch.arange(5) * 3 % num_joints).repeat(b, 1)
    types = torch.tensor([0, 0, 1, 2, 0]).repeat(b, 1)
    data = torch.tensor([0.1, 1.0, 0.2, 0.0, 0.0, 1.0]).repeat(b, 5, 1)
    return EffectorBatch(joint_ids.to(device), types.to(device), data.to(device),
                         torch.zeros(b, 5, device=device), torch.ones(b, 5, device=device))


def _best_seconds(graph, inputs, runs: int = 3) -> float:
    best = float("inf")
    for _ in range(runs):
        start = time.perf_counter()
        graph(*inputs)
        best = min(best, time.perf_counter() - start)
    return best


class FastForward:
    """Runs a model's forward (plus quaternion conversions) traced where it can.

    ``FastForward(model, enabled)`` (``one_pose_graph=False`` runs batch 1 on the
    general graph too); call it with a float32 :class:`EffectorBatch` on the
    model's device under ``torch.inference_mode``. ``describe()`` says which path runs.
    """

    def __init__(self, model: nn.Module, enabled: bool = True, one_pose_graph: bool = True):
        self.model = model
        self._want_one_pose_graph = bool(one_pose_graph)  # False: batch 1 runs the general graph (benchmarks)
        self._module = _PoseGraph(model).eval()
        self.enabled = bool(enabled) and bool(getattr(model, "traceable", False))
        self._graph: Optional[torch.jit.ScriptModule] = None
        self._onednn_graph: Optional[torch.jit.ScriptModule] = None  # used from _onednn_from
        self._onednn_module: Optional[nn.Module] = None  # what it traces, run eagerly
        self._onednn_from: Optional[int] = None
        self._one_pose_graph: Optional[torch.jit.ScriptModule] = None  # batch 1, when faster
        self._one_pose_module: Optional[nn.Module] = None  # what it traces, run eagerly
        self._traced = False  # tracing was attempted (it happens once)
        self._checked: Dict[Tuple[int, int], bool] = {}  # (B, N) -> graph agrees there
        self._lock = threading.Lock()

    def describe(self) -> str:
        """``"eager"``, or ``"traced"`` and how many shapes it has been checked on."""
        if not self.enabled or (self._traced and self._graph is None):
            return "eager"
        one_pose = ", a one-pose graph" if self._one_pose_graph is not None else ""
        onednn = f", oneDNN linears from batch {self._onednn_from}" if self._onednn_from else ""
        return f"traced ({sum(self._checked.values())} shapes checked{one_pose}{onednn})"

    def uses_graph_for(self, batch_size: int, num_effectors: int) -> bool:
        """Whether a batch of this shape runs on the traced graph (after its first solve)."""
        return self._graph is not None and self._checked.get((batch_size, num_effectors), False)

    def uses_one_pose_graph(self) -> bool:
        """Whether a lone request (batch 1) runs on the one-pose graph."""
        return self._one_pose_graph is not None

    def uses_onednn_for(self, batch_size: int) -> bool:
        """Whether a batch of this size runs on the oneDNN-linear graph."""
        return self._onednn_from is not None and batch_size >= self._onednn_from

    def __call__(self, batch: EffectorBatch) -> PoseTensors:
        shape = (batch.batch_size, batch.num_effectors)
        if not (self.enabled and 1 <= shape[0] <= MAX_TRACED_BATCH and 1 <= shape[1] <= MAX_TRACED_EFFECTORS):
            return eager_pose(self.model, batch)
        graph = self.prepare()
        agrees = self._checked.get(shape)
        if graph is None or agrees is False:
            return eager_pose(self.model, batch)
        reference = self._module
        if shape[0] == 1 and self._one_pose_graph is not None:
            graph, reference = self._one_pose_graph, self._one_pose_module
        elif self.uses_onednn_for(shape[0]):
            graph, reference = self._onednn_graph, self._onednn_module
        if agrees is None:
            return self._check_shape(graph, reference, batch, shape)
        return PoseTensors(*graph.forward(*_inputs(batch)))  # .forward: no module-hook machinery

    def prepare(self) -> Optional[torch.jit.ScriptModule]:
        """Trace now if not yet done (e.g. at start-up); the graph, or ``None`` if eager."""
        if not self.enabled:
            return None
        if not self._traced:
            with self._lock:
                if not self._traced:  # another thread may have traced it meanwhile
                    self._graph = self._trace(self._module)
                    if self._graph is not None:
                        if self._want_one_pose_graph:
                            self._add_one_pose_graph()
                        self._add_onednn_graph()
                    self._traced = True
        return self._graph

    # ------------------------------------------------------------ internals
    def _check_shape(self, graph, reference: nn.Module, batch: EffectorBatch,
                     shape: Tuple[int, int]) -> PoseTensors:
        """First batch of a new shape: run the graph and the eager module it was traced
        from; trust the graph with that shape if they agree."""
        expected = PoseTensors(*reference(*_inputs(batch)))
        got = PoseTensors(*graph(*_inputs(batch)))
        difference = pose_difference(expected, got)
        agrees = difference <= AGREEMENT
        if not agrees:
            log.warning("protores: the traced forward pass differs from the eager one by %g for "
                        "batch %d x %d effectors; that shape runs eagerly", difference, *shape)
        self._checked[shape] = agrees
        # The graph's answer where it is trusted, so a request gets the same bytes whether or
        # not it was the first of its shape (two clients sending it must see one answer).
        return got if agrees else expected

    def _device(self) -> torch.device:
        return self.model.offsets.device if hasattr(self.model, "offsets") else torch.device("cpu")

    def _add_one_pose_graph(self) -> None:
        """Trace the one-pose graph and keep it if a lone request runs faster on it."""
        try:
            module = _PoseGraph(_with_linears(self.model, _OneRowLinear)).eval()
        except Exception as exc:
            log.info("protores: no one-pose graph (%s)", exc)
            return
        graph = self._trace(module, quiet=True, batch_size=1)
        if graph is None:
            return
        inputs = _inputs(_calibration_batch(int(getattr(self.model, "num_joints", 4)), self._device(), 1))
        with torch.inference_mode():
            for candidate in (self._graph, graph):  # the first runs of a shape profile it
                candidate(*inputs)
            # Interleaved, best of several: the start-up machine may be busy.
            general = one_pose = float("inf")
            for _ in range(5):
                general = min(general, _best_seconds(self._graph, inputs, runs=5))
                one_pose = min(one_pose, _best_seconds(graph, inputs, runs=5))
        if one_pose < general:
            self._one_pose_graph, self._one_pose_module = graph, module

    def _add_onednn_graph(self) -> None:
        """Trace the oneDNN-linear graph and keep it from the batch size where it is faster."""
        if self._device().type != "cpu" or not torch.backends.mkldnn.is_available():
            return
        try:
            module = _PoseGraph(_with_linears(self.model, _OneDnnLinear)).eval()
        except Exception as exc:
            log.info("protores: no oneDNN linear layers (%s)", exc)
            return
        graph = self._trace(module, quiet=True)
        if graph is None:
            return
        num_joints = int(getattr(self.model, "num_joints", 4))
        with torch.inference_mode():
            for b in (2, 4, 8, 16, 32, MAX_TRACED_BATCH):
                inputs = _inputs(_calibration_batch(num_joints, self._device(), b))
                for candidate in (self._graph, graph):  # the first runs of a size profile it
                    candidate(*inputs)
                if _best_seconds(graph, inputs) < 0.9 * _best_seconds(self._graph, inputs):
                    self._onednn_graph, self._onednn_module, self._onednn_from = graph, module, b
                    return

    def _trace(self, module: nn.Module, quiet: bool = False,
               batch_size: int = 2) -> Optional[torch.jit.ScriptModule]:
        """A frozen, optimised trace of ``module``, or ``None`` (logged) if tracing fails.

        ``batch_size`` 2 (the general graph: any batch) or 1 (the one-pose graph, whose
        batch size the trace may hold as a constant: it only ever runs batch 1).
        """
        device = self._device()
        num_joints = int(getattr(self.model, "num_joints", 4))
        try:
            # Tracing must record ordinary tensors whatever mode the caller is in.
            with torch.inference_mode(False), torch.no_grad(), warnings.catch_warnings():
                # The trace warns where Python reads sizes (FK's branches): expected here.
                warnings.simplefilter("ignore", torch.jit.TracerWarning)
                batch = _tracing_batch(num_joints, device)
                if batch_size == 1:
                    batch = batch.rows(torch.tensor([0], device=device))
                inputs = _inputs(batch)
                traced = torch.jit.trace(module, inputs, check_trace=False)
                graph = torch.jit.freeze(traced.eval())
                try:
                    graph = torch.jit.optimize_for_inference(graph)
                except Exception as exc:  # some builds lack a pass; the frozen graph is fine
                    log.info("optimize_for_inference unavailable (%s); using the frozen trace", exc)
                # The first runs of a TorchScript graph profile and optimise it: do them now.
                for _ in range(2):
                    graph(*inputs)
        except Exception as exc:
            if quiet:
                log.info("protores: tracing a second forward pass (oneDNN or one-pose) failed (%s)", exc)
            else:
                log.warning("protores: tracing the forward pass failed (%s); solving eagerly", exc)
            return None
        return graph
