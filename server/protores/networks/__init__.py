"""The networks: ProtoRes and the paper's baselines, their shared pieces, and the registry
that lets a checkpoint name any of them.

* :mod:`.protores` — ProtoRes (architecture name ``"protores"``),
* :mod:`.transformer` — the Transformer baseline (``"transformer"``),
* :mod:`.masked_fcr` — the masked fully connected residual network (``"masked_fcr"``),
* :mod:`.blocks` — FC blocks, the row mean, the centroid, the output assembly,
* :mod:`.registry` — name → class (:func:`find_architecture`).

Importing this package registers the three. Each class exposes ``PRESETS`` (name →
settings) and ``resolve_config(config, preset)`` (ProtoRes': the module functions). The
classic IK baseline is not a network and stays in the training package.
"""
from .blocks import ModelOutput, count_parameters, weighted_mean_rows
from .masked_fcr import MaskedFCR
from .protores import DEFAULT_CONFIG, PRESETS, ProtoRes, resolve_config
from .registry import ARCHITECTURES, find_architecture, register_architecture
from .transformer import EffectorTransformer

register_architecture("protores", ProtoRes)
register_architecture("transformer", EffectorTransformer)
register_architecture("masked_fcr", MaskedFCR)

BASELINE_ARCHITECTURES = {"transformer": EffectorTransformer, "masked_fcr": MaskedFCR}

__all__ = ["ProtoRes", "PRESETS", "DEFAULT_CONFIG", "resolve_config", "EffectorTransformer", "MaskedFCR",
           "BASELINE_ARCHITECTURES", "ModelOutput", "count_parameters", "weighted_mean_rows", "ARCHITECTURES",
           "register_architecture", "find_architecture"]
