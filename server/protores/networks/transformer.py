"""The Transformer baseline of the ProtoRes paper.

Each effector row ``[centred data (6), tolerance (1), joint embedding (32), type
embedding (32)]`` is projected to ``d_model`` (128) and fed to ``nn.Transformer`` (8 heads,
2 encoder and 2 decoder layers, feed-forward 1024). The decoder's queries are ``J``
learned joint-id embeddings (one per skeleton joint); there is no positional encoding,
so the model is invariant to the order of the effector rows. Padding rows (weight 0) are
masked out of attention with ``key_padding_mask``. A linear head maps each decoded joint
to 3 positions (centroid frame) and 6 rotation values (6D, offset so zero is identity).

Translation invariance and the output assembly (GPD root, FK) are the same as ProtoRes'
(:func:`.blocks.positional_centroid`, :func:`.blocks.pose_from_decoders`).
Conventions: right-handed, Y up, metres; matrices act on column vectors.

Runtime code (checkpoints of it are servable): it must run on torch 1.13 as well as 2.x.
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
    ModelOutput,
    attach_skeleton,
    centre_effector_data,
    pose_from_decoders,
    positional_centroid,
)

__all__ = ["EffectorTransformer", "TRANSFORMER_DEFAULT_CONFIG", "TRANSFORMER_PRESETS"]

TRANSFORMER_DEFAULT_CONFIG: Dict = {
    "d_model": 128,
    "heads": 8,
    "encoder_layers": 2,
    "decoder_layers": 2,
    "feedforward": 1024,
    "dropout": 0.01,
    "joint_embedding_dim": 32,
    "type_embedding_dim": 32,
}

# The paper fixes one configuration; every ProtoRes preset name maps to it so that
# `--preset` means the same across architectures, except "tiny" (tests only).
TRANSFORMER_PRESETS: Dict[str, Dict] = {
    "paper": {},
    "medium": {},
    "small": {},
    "tiny": {"d_model": 32, "heads": 4, "encoder_layers": 1, "decoder_layers": 1, "feedforward": 64},
}


def _resolve(defaults: Dict, presets: Dict[str, Dict], config: Optional[Dict], preset: Optional[str]) -> Dict:
    out = copy.deepcopy(defaults)
    if preset is not None:
        if preset not in presets:
            raise ProtoresError(f"unknown preset {preset!r}; presets are {sorted(presets)}")
        out.update(presets[preset])
    for key, value in (config or {}).items():
        if key not in defaults:
            raise ProtoresError(f"unknown model setting {key!r}; settings are {sorted(defaults)}")
        out[key] = value
    return out


class EffectorTransformer(nn.Module):
    """Transformer baseline; build as ``EffectorTransformer(config, skeleton)``."""

    PRESETS = TRANSFORMER_PRESETS
    DEFAULT_CONFIG = TRANSFORMER_DEFAULT_CONFIG

    @staticmethod
    def resolve_config(config: Optional[Dict] = None, preset: Optional[str] = None) -> Dict:
        """Defaults, then ``preset``'s values, then ``config`` (unknown keys are errors)."""
        return _resolve(TRANSFORMER_DEFAULT_CONFIG, TRANSFORMER_PRESETS, config, preset)

    def __init__(self, config: Dict, skeleton: Skeleton):
        super().__init__()
        cfg = self.resolve_config(config)
        self.config = cfg
        j = attach_skeleton(self, skeleton)
        d = int(cfg["d_model"])
        self.register_buffer("identity_6d", torch.tensor(IDENTITY_6D, dtype=torch.float32))
        self.joint_embedding = nn.Embedding(j, int(cfg["joint_embedding_dim"]))
        self.type_embedding = nn.Embedding(3, int(cfg["type_embedding_dim"]))
        row_dim = 6 + 1 + int(cfg["joint_embedding_dim"]) + int(cfg["type_embedding_dim"])
        self.input_projection = nn.Linear(row_dim, d)
        self.joint_queries = nn.Embedding(j, d)
        layer = nn.TransformerEncoderLayer(d, int(cfg["heads"]), int(cfg["feedforward"]),
                                           float(cfg["dropout"]), batch_first=True)
        # The nested-tensor fast path (eval only) would compute padded requests
        # differently from training; the plain path keeps both the same.
        encoder = nn.TransformerEncoder(layer, int(cfg["encoder_layers"]), nn.LayerNorm(d),
                                        enable_nested_tensor=False)
        self.transformer = nn.Transformer(
            d_model=d,
            nhead=int(cfg["heads"]),
            num_encoder_layers=int(cfg["encoder_layers"]),
            num_decoder_layers=int(cfg["decoder_layers"]),
            dim_feedforward=int(cfg["feedforward"]),
            dropout=float(cfg["dropout"]),
            batch_first=True,
            custom_encoder=encoder,
        )
        self.head = nn.Linear(d, 3 + 6)

    def forward(self, effectors: EffectorBatch) -> ModelOutput:
        effectors = effectors.to(self.offsets.device, self.offsets.dtype)
        centroid = positional_centroid(effectors)
        rows = torch.cat(
            (
                centre_effector_data(effectors, centroid),
                effectors.tolerances.unsqueeze(-1),
                self.joint_embedding(effectors.joint_ids),
                self.type_embedding(effectors.types),
            ),
            dim=-1,
        )
        source = self.input_projection(rows)
        padding = effectors.weights <= 0
        # A request with no real effector would mask every key (NaN attention); keep its
        # first row visible, which its zero weight already makes meaningless elsewhere.
        padding = padding & ~(padding.all(dim=1, keepdim=True) & (torch.arange(padding.shape[1], device=padding.device) == 0))
        b = source.shape[0]
        queries = self.joint_queries.weight.unsqueeze(0).expand(b, -1, -1)
        decoded = self.transformer(
            source, queries, src_key_padding_mask=padding, memory_key_padding_mask=padding
        )
        out = self.head(decoded)  # (B, J, 9)
        positions = out[..., :3] + centroid.unsqueeze(1)
        rotations_6d = out[..., 3:] + self.identity_6d
        return pose_from_decoders(positions, rotations_6d, self.offsets, self.parents)
