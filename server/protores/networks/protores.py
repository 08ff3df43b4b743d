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

Its shared pieces (FC blocks, centroid, output assembly) are :mod:`.blocks`; it is
registered as ``"protores"`` in :mod:`.registry` by the package.
"""
from __future__ import annotations

import copy
from typing import Dict, Optional

import torch
from torch import nn

from ..effectors import EffectorBatch
from ..errors import ProtoresError
from ..skeleton import Skeleton
from .blocks import (
    IDENTITY_6D,
    FCBlock,
    FCResidualStack,
    ModelOutput,
    attach_skeleton,
    centre_effector_data,
    pose_from_decoders,
    positional_centroid,
    weighted_mean_rows,
)

__all__ = ["ProtoRes", "PRESETS", "DEFAULT_CONFIG", "resolve_config"]

NUM_EFFECTOR_TYPES = 3
EFFECTOR_DATA_DIM = 6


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
