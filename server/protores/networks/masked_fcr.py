"""The Masked-FCR baseline of the ProtoRes paper.

A fixed table of ``J × 3`` slots (one per joint and effector type). Each effector's
``[centred data (6), tolerance (1)]`` is written into its slot; every empty slot holds a
learned placeholder vector instead. The flattened table goes through an FC-residual
stack to a pose embedding, then through the same global position decoder and inverse
kinematics decoder as ProtoRes (:class:`.blocks.FCResidualStack` pieces and
:func:`.blocks.pose_from_decoders`). Two effectors on the same slot: only one
is kept (the table has room for one; the sampler and the eval-set files never
put two effectors on one slot).

Conventions: right-handed, Y up, metres; matrices act on column vectors.
"""
from __future__ import annotations

from typing import Dict, Optional

import torch
from torch import nn

from ..effectors import EffectorBatch
from ..skeleton import Skeleton
from .blocks import (
    IDENTITY_6D,
    FCResidualStack,
    ModelOutput,
    attach_skeleton,
    centre_effector_data,
    pose_from_decoders,
    positional_centroid,
)
from .protores import PRESETS as PROTORES_PRESETS, resolve_config as resolve_protores_config

__all__ = ["MaskedFCR", "SLOT_FEATURES"]

SLOT_FEATURES = 7  # data (6) + tolerance (1)
NUM_TYPES = 3


class MaskedFCR(nn.Module):
    """Masked-FCR baseline; build as ``MaskedFCR(config, skeleton)``.

    Takes ProtoRes' settings and presets (width, layers, encoder/gpd/ikd blocks, dropout,
    negative slope; the embedding sizes are unused) so "same preset" means same width.
    """

    PRESETS = PROTORES_PRESETS

    @staticmethod
    def resolve_config(config: Optional[Dict] = None, preset: Optional[str] = None) -> Dict:
        return resolve_protores_config(config, preset)

    def __init__(self, config: Dict, skeleton: Skeleton):
        super().__init__()
        cfg = self.resolve_config(config)
        self.config = cfg
        j = attach_skeleton(self, skeleton)
        width, layers = int(cfg["width"]), int(cfg["layers"])
        dropout, slope = float(cfg["dropout"]), float(cfg["negative_slope"])
        self.register_buffer("identity_6d", torch.tensor(IDENTITY_6D, dtype=torch.float32).repeat(j))
        self.placeholders = nn.Parameter(torch.zeros(j * NUM_TYPES, SLOT_FEATURES))
        nn.init.normal_(self.placeholders, std=0.1)
        table_dim = j * NUM_TYPES * SLOT_FEATURES
        self.encoder = FCResidualStack(table_dim, width, layers, int(cfg["encoder_blocks"]), width, dropout, slope)
        self.gpd = FCResidualStack(width, width, layers, int(cfg["gpd_blocks"]), 3 * j, dropout, slope)
        self.ikd = FCResidualStack(3 * j + width, width, layers, int(cfg["ikd_blocks"]), 6 * j, dropout, slope)

    def slot_table(self, effectors: EffectorBatch, centred_data: torch.Tensor) -> torch.Tensor:
        """``(B, J*3*7)`` flattened slot table: effector values or learned placeholders."""
        b, n = effectors.joint_ids.shape
        slots = effectors.joint_ids * NUM_TYPES + effectors.types  # (B, N)
        values = torch.cat((centred_data, effectors.tolerances.unsqueeze(-1)), dim=-1)
        real = (effectors.weights > 0)
        table = self.placeholders.unsqueeze(0).expand(b, -1, -1)
        # Padding rows are sent to a scratch slot past the end and dropped.
        scratch = table.shape[1]
        index = torch.where(real, slots, torch.full_like(slots, scratch))
        extended = torch.cat((table, table.new_zeros(b, 1, SLOT_FEATURES)), dim=1)
        extended = extended.scatter(1, index.unsqueeze(-1).expand(-1, -1, SLOT_FEATURES), values)
        filled = torch.zeros(b, scratch + 1, dtype=values.dtype, device=values.device)
        filled = filled.scatter(1, index, torch.ones_like(index, dtype=values.dtype))[:, :scratch]
        # Keep the placeholder's gradient path for empty slots only.
        table = torch.where(filled.unsqueeze(-1) > 0, extended[:, :scratch], table)
        return table.reshape(b, -1)

    def forward(self, effectors: EffectorBatch) -> ModelOutput:
        effectors = effectors.to(self.offsets.device, self.offsets.dtype)
        centroid = positional_centroid(effectors)
        embedding = self.encoder(self.slot_table(effectors, centre_effector_data(effectors, centroid)))
        b, j = embedding.shape[0], self.num_joints
        local_positions = self.gpd(embedding).view(b, j, 3)
        root_relative = local_positions - local_positions[:, :1]
        rotations_6d = self.ikd(torch.cat((root_relative.reshape(b, 3 * j), embedding), dim=-1))
        rotations_6d = (rotations_6d + self.identity_6d).view(b, j, 6)
        return pose_from_decoders(local_positions + centroid.unsqueeze(1), rotations_6d, self.offsets, self.parents)
