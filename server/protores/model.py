"""The ProtoRes network: a variable set of effectors in, a full pose out.

Pipeline (one forward pass, batched over ``B`` requests of ``N`` effector rows):

1. **Translation invariance.** The blend-weighted centroid of the ``POSITION``
   effectors is subtracted from position targets and look-at targets (a request with no
   position effector uses centroid 0). The centroid is added back to the predicted
   positions, so translating every positional input translates the pose exactly and
   leaves local rotations untouched.
2. **Effector encoding.** Each row is ``[data (6), tolerance (1), joint embedding,
   type embedding]``.
3. **Prototype-subtract-accumulate encoder.** ``R`` FC blocks over the rows; block ``r``
   gives a backcast ``b_r`` and a forecast ``f_r`` per row; the prototype
   ``p_r = p_{r-1} + wmean(f_r)`` is a *blend-weighted* mean over rows
   (``sum(w f) / sum(w)``), and the next input is ``ReLU(b_r - p_r / r)``. The pose
   embedding is ``p_R``. Because only weighted sums touch the rows, an effector of
   weight 0 (padding) has no influence at all, and row order does not matter.
4. **Global position decoder (GPD).** FC-residual stack on the embedding; the summed
   forecasts are ``3J`` unconstrained joint positions (centroid frame).
5. **Inverse kinematics decoder (IKD).** Input ``concat(GPD positions relative to the
   GPD root, embedding)``; summed forecasts are ``6J`` local rotations in 6D (first two
   matrix columns; the root's is its world rotation), offset so that an all-zero output
   is the identity.
6. **FK** (:func:`protores.kinematics.forward_kinematics`) of the IKD rotations from the
   GPD root position, with the skeleton's rest offsets held as a buffer.

Conventions: right-handed, Y up, metres; matrices act on column vectors.

Architectures are registered by name (``ARCHITECTURES``) so checkpoints can rebuild any
of them; every one is built as ``Cls(config, skeleton)`` and maps an
:class:`~protores.effectors.EffectorBatch` to a :class:`ModelOutput`. ProtoRes registers
here; the paper's baseline networks in :mod:`protores.networks` (loaded on first need by
:func:`find_architecture`).
"""
from __future__ import annotations

import copy
import importlib
from dataclasses import dataclass
from typing import Dict, List, Optional, Tuple, Type

import torch
from torch import nn

from .effectors import LOOK_AT, POSITION, EffectorBatch
from .errors import ProtoresError
from .kinematics import forward_kinematics
from .rotations import rotation_6d_to_matrix
from .skeleton import Skeleton

__all__ = [
    "ModelOutput",
    "FCBlock",
    "ProtoRes",
    "PRESETS",
    "DEFAULT_CONFIG",
    "ARCHITECTURES",
    "register_architecture",
    "find_architecture",
    "resolve_config",
    "count_parameters",
    "positional_centroid",
    "weighted_mean_rows",
    "pose_from_decoders",
    "attach_skeleton",
]

NUM_EFFECTOR_TYPES = 3
EFFECTOR_DATA_DIM = 6
# 6D of the identity rotation: columns x = (1, 0, 0), y = (0, 1, 0).
IDENTITY_6D = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0)


@dataclass
class ModelOutput:
    """What every architecture returns (all float tensors on the model's device).

    Attributes:
        gpd_positions: ``(B, J, 3)`` the global position decoder's unconstrained joint
            positions, world frame, metres.
        local_rotations: ``(B, J, 3, 3)`` per joint in its parent's frame (root: world).
        root_positions: ``(B, 3)`` world, metres (the GPD's root position).
        global_rotations: ``(B, J, 3, 3)`` FK world rotations.
        global_positions: ``(B, J, 3)`` FK world positions of ``local_rotations`` placed
            at ``root_positions``.
    """

    gpd_positions: torch.Tensor
    local_rotations: torch.Tensor
    root_positions: torch.Tensor
    global_rotations: torch.Tensor
    global_positions: torch.Tensor


# ---------------------------------------------------------------- registry
ARCHITECTURES: Dict[str, Type[nn.Module]] = {}


def register_architecture(name: str, cls: Type[nn.Module]) -> Type[nn.Module]:
    """Make ``cls`` buildable from checkpoints as ``name``; returns ``cls``.

    ``cls(config: dict, skeleton: Skeleton)`` must build the module and its
    ``forward(EffectorBatch)`` must return a :class:`ModelOutput`.
    """
    existing = ARCHITECTURES.get(name)
    if existing is not None and existing is not cls:
        raise ValueError(f"architecture {name!r} is already registered to {existing.__name__}")
    ARCHITECTURES[name] = cls
    return cls


def find_architecture(name: str) -> Optional[Type[nn.Module]]:
    """The class registered as ``name``, or ``None``.

    The baseline networks (:mod:`protores.networks`) build on this module's pieces, so
    they cannot be imported here at load time; an unknown name imports them once.
    """
    if name not in ARCHITECTURES:
        importlib.import_module("protores.networks")
    return ARCHITECTURES.get(name)


# ---------------------------------------------------------------- settings
DEFAULT_CONFIG: Dict = {
    "width": 512,  # hidden width of every FC block
    "layers": 3,  # fully connected layers per block (L)
    "encoder_blocks": 3,  # R
    "gpd_blocks": 3,
    "ikd_blocks": 3,
    "joint_embedding_dim": 32,
    "type_embedding_dim": 32,
    "dropout": 0.01,
    "negative_slope": 0.01,  # LeakyReLU inside the blocks
}

PRESETS: Dict[str, Dict] = {
    # The paper's network: about 41 M parameters.
    "paper": {"width": 1024, "layers": 3, "encoder_blocks": 3, "gpd_blocks": 3, "ikd_blocks": 3},
    # CPU-sized variants (their speeds: docs/performance.md).
    "medium": {"width": 512, "layers": 3, "encoder_blocks": 3, "gpd_blocks": 3, "ikd_blocks": 3},
    # The shipped model's size: cheap encoder (it runs once per effector row), deeper
    # decoders (they run once per pose).
    "small": {"width": 128, "layers": 2, "encoder_blocks": 2, "gpd_blocks": 2, "ikd_blocks": 3},
    "tiny": {"width": 128, "layers": 2, "encoder_blocks": 2, "gpd_blocks": 1, "ikd_blocks": 1},
}


def resolve_config(config: Optional[Dict] = None, preset: Optional[str] = None) -> Dict:
    """A full ProtoRes config: defaults, then ``preset``'s values, then ``config``.

    Unknown keys raise :class:`ProtoresError` (a typo should not be silently ignored).
    """
    out = copy.deepcopy(DEFAULT_CONFIG)
    if preset is not None:
        if preset not in PRESETS:
            raise ProtoresError(f"unknown preset {preset!r}; presets are {sorted(PRESETS)}")
        out.update(PRESETS[preset])
    for key, value in (config or {}).items():
        if key not in DEFAULT_CONFIG:
            raise ProtoresError(f"unknown model setting {key!r}; settings are {sorted(DEFAULT_CONFIG)}")
        out[key] = value
    for key in ("width", "layers", "encoder_blocks", "gpd_blocks", "ikd_blocks",
                "joint_embedding_dim", "type_embedding_dim"):
        if int(out[key]) < 1:
            raise ProtoresError(f"model setting {key!r} must be >= 1, got {out[key]!r}")
    return out


def count_parameters(module: nn.Module) -> int:
    """Number of trainable scalars."""
    return sum(p.numel() for p in module.parameters() if p.requires_grad)


# ---------------------------------------------------------------- pieces
class FCBlock(nn.Module):
    """One fully connected block with a forecast and (optionally) a backcast.

    ``h = act(Lin(in→w)(x))``, then ``L−1`` times ``h = act(Lin(w→w)(h))`` with dropout;
    forecast ``f = Lin(w→out)(h)``; backcast ``b = ReLU(h + Lin(in→w)(x))`` (width ``w``).
    The last block of a stack has no use for a backcast and is built without one, so
    every parameter receives a gradient (DDP requires that).
    """

    def __init__(self, in_dim: int, width: int, layers: int, out_dim: int,
                 dropout: float, negative_slope: float, with_backcast: bool = True):
        super().__init__()
        linears = [nn.Linear(in_dim, width)] + [nn.Linear(width, width) for _ in range(layers - 1)]
        self.linears = nn.ModuleList(linears)
        self.activation = nn.LeakyReLU(negative_slope)
        self.dropout = nn.Dropout(dropout)
        self.forecast = nn.Linear(width, out_dim)
        self.backcast_skip = nn.Linear(in_dim, width) if with_backcast else None

    def forward(self, x: torch.Tensor) -> Tuple[Optional[torch.Tensor], torch.Tensor]:
        h = x
        # Dropout is the identity in eval mode; skipping its call saves real time at batch 1.
        drop = self.training and self.dropout.p > 0
        for linear in self.linears:
            h = self.activation(linear(h))
            if drop:
                h = self.dropout(h)
        forecast = self.forecast(h)
        backcast = torch.relu(h + self.backcast_skip(x)) if self.backcast_skip is not None else None
        return backcast, forecast


class FCResidualStack(nn.Module):
    """Blocks in sequence; block ``r+1`` reads block ``r``'s backcast; forecasts summed."""

    def __init__(self, in_dim: int, width: int, layers: int, blocks: int, out_dim: int,
                 dropout: float, negative_slope: float):
        super().__init__()
        self.blocks = nn.ModuleList(
            FCBlock(in_dim if r == 0 else width, width, layers, out_dim, dropout,
                    negative_slope, with_backcast=r < blocks - 1)
            for r in range(blocks)
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        total = None
        for block in self.blocks:
            x, forecast = block(x)
            total = forecast if total is None else total + forecast
        return total


def weighted_mean_rows(values: torch.Tensor, weights: torch.Tensor) -> torch.Tensor:
    """Blend-weighted mean over the row axis: ``sum_i w_i v_i / sum_i w_i``.

    ``values (B, N, D)``, ``weights (B, N)`` → ``(B, D)``. Rows of weight 0 contribute
    nothing; an all-zero weight row gives 0 (not NaN). Scaling all weights of a row by
    any positive number leaves its mean unchanged (no floor on the sum: a floor made
    tiny weights shrink the mean towards 0).
    """
    total = (values * weights.unsqueeze(-1)).sum(dim=1)
    norm = weights.sum(dim=1, keepdim=True)
    return total / torch.where(norm > 0, norm, torch.ones_like(norm))


def positional_centroid(effectors: EffectorBatch) -> torch.Tensor:
    """``(B, 3)`` blend-weighted centroid of the ``POSITION`` targets (0 when none)."""
    position_weights = effectors.weights * (effectors.types == POSITION).to(effectors.weights.dtype)
    return weighted_mean_rows(effectors.data[..., :3], position_weights)


def centre_effector_data(effectors: EffectorBatch, centroid: torch.Tensor) -> torch.Tensor:
    """``(B, N, 6)`` data rows with ``centroid`` subtracted from position/look-at points."""
    is_point = (effectors.types == POSITION) | (effectors.types == LOOK_AT)
    shift = centroid.unsqueeze(1) * is_point.unsqueeze(-1).to(centroid.dtype)
    data = effectors.data
    return torch.cat((data[..., :3] - shift, data[..., 3:]), dim=-1)


def attach_skeleton(module: nn.Module, skeleton: Skeleton) -> int:
    """Give an architecture what :func:`pose_from_decoders` needs; returns ``J``.

    Sets ``skeleton``, ``parents`` and ``num_joints`` and registers the rest offsets as
    the float32 buffer ``offsets`` (saved in checkpoints, moved with the module).
    """
    module.skeleton = skeleton
    module.parents = list(skeleton.parents)
    module.num_joints = skeleton.num_joints
    module.register_buffer("offsets", torch.as_tensor(skeleton.offsets, dtype=torch.float32))
    return module.num_joints


def pose_from_decoders(gpd_positions: torch.Tensor, rotations_6d: torch.Tensor,
                       offsets: torch.Tensor, parents: List[int]) -> ModelOutput:
    """Assemble a :class:`ModelOutput` from world-frame GPD positions and 6D rotations.

    ``gpd_positions (B, J, 3)``, ``rotations_6d (B, J, 6)``; the root position is the
    GPD's root; global pose by FK. Shared by every architecture.
    """
    local_rotations = rotation_6d_to_matrix(rotations_6d)
    root_positions = gpd_positions[:, 0]
    global_rotations, global_positions = forward_kinematics(
        local_rotations, root_positions, offsets, parents
    )
    return ModelOutput(gpd_positions, local_rotations, root_positions, global_rotations, global_positions)


# ---------------------------------------------------------------- the network
class ProtoRes(nn.Module):
    """ProtoRes (see the module docstring). Build as ``ProtoRes(config, skeleton)``.

    ``config`` is resolved through :func:`resolve_config` (missing keys take defaults).
    """

    # Its forward branches only on shapes, never on values, so a trace per shape is exact
    # (protores.fast_forward traces architectures that say so).
    traceable = True

    def __init__(self, config: Dict, skeleton: Skeleton):
        super().__init__()
        cfg = resolve_config(config)
        self.config = cfg
        j = attach_skeleton(self, skeleton)
        width, layers = int(cfg["width"]), int(cfg["layers"])
        dropout, slope = float(cfg["dropout"]), float(cfg["negative_slope"])
        self.register_buffer("identity_6d", torch.tensor(IDENTITY_6D, dtype=torch.float32).repeat(j))

        self.joint_embedding = nn.Embedding(j, int(cfg["joint_embedding_dim"]))
        self.type_embedding = nn.Embedding(NUM_EFFECTOR_TYPES, int(cfg["type_embedding_dim"]))
        row_dim = EFFECTOR_DATA_DIM + 1 + int(cfg["joint_embedding_dim"]) + int(cfg["type_embedding_dim"])
        blocks = int(cfg["encoder_blocks"])
        self.encoder = nn.ModuleList(
            FCBlock(row_dim if r == 0 else width, width, layers, width, dropout, slope,
                    with_backcast=r < blocks - 1)
            for r in range(blocks)
        )
        self.gpd = FCResidualStack(width, width, layers, int(cfg["gpd_blocks"]), 3 * j, dropout, slope)
        self.ikd = FCResidualStack(3 * j + width, width, layers, int(cfg["ikd_blocks"]), 6 * j,
                                   dropout, slope)

    def encode(self, effectors: EffectorBatch, centred_data: torch.Tensor) -> torch.Tensor:
        """``(B, width)`` pose embedding ``p_R`` of the (centred) effector rows."""
        rows = torch.cat(
            (
                centred_data,
                effectors.tolerances.unsqueeze(-1),
                self.joint_embedding(effectors.joint_ids),
                self.type_embedding(effectors.types),
            ),
            dim=-1,
        )
        weights = effectors.weights
        x = rows
        prototype = None
        for r, block in enumerate(self.encoder, start=1):
            backcast, forecast = block(x)
            mean = weighted_mean_rows(forecast, weights)
            prototype = mean if prototype is None else prototype + mean
            if backcast is not None:
                x = torch.relu(backcast - (prototype / r).unsqueeze(1))
        return prototype

    def forward(self, effectors: EffectorBatch) -> ModelOutput:
        dtype = self.offsets.dtype
        effectors = effectors.to(self.offsets.device, dtype)
        centroid = positional_centroid(effectors)
        embedding = self.encode(effectors, centre_effector_data(effectors, centroid))
        b, j = embedding.shape[0], self.num_joints
        local_positions = self.gpd(embedding).view(b, j, 3)  # centroid frame
        root_relative = local_positions - local_positions[:, :1]
        rotations_6d = self.ikd(torch.cat((root_relative.reshape(b, 3 * j), embedding), dim=-1))
        rotations_6d = (rotations_6d + self.identity_6d).view(b, j, 6)
        return pose_from_decoders(local_positions + centroid.unsqueeze(1), rotations_6d,
                                  self.offsets, self.parents)


register_architecture("protores", ProtoRes)
