"""Baselines the paper compares ProtoRes against.

* :mod:`.transformer` — the Transformer (``"transformer"``),
* :mod:`.masked_fcr` — the masked fully connected residual network (``"masked_fcr"``),
* :mod:`.classic_ik` — a non-learned iterative IK solver (FinalIK's role; not a module).

Importing this package registers the two learned baselines with
:func:`protores.model.register_architecture`, so checkpoints of them load through
:func:`protores.checkpoint.load_checkpoint` and train with ``protores train --arch``.
Each architecture class exposes ``PRESETS`` (name → settings) and
``resolve_config(config, preset)``.
"""
from protores.model import register_architecture

from .masked_fcr import MaskedFCR
from .transformer import EffectorTransformer

register_architecture("transformer", EffectorTransformer)
register_architecture("masked_fcr", MaskedFCR)

BASELINE_ARCHITECTURES = {"transformer": EffectorTransformer, "masked_fcr": MaskedFCR}

__all__ = ["EffectorTransformer", "MaskedFCR", "BASELINE_ARCHITECTURES"]
