"""The baseline networks of the ProtoRes paper, servable like ProtoRes itself.

* :mod:`.transformer` — the Transformer (architecture name ``"transformer"``),
* :mod:`.masked_fcr` — the masked fully connected residual network (``"masked_fcr"``).

ProtoRes (``"protores"``) lives in :mod:`protores.model`, which holds the registry.
Importing this package registers the two baselines with
:func:`protores.model.register_architecture`; :func:`protores.model.find_architecture`
imports it on first need (these modules build on the model's pieces, so the model cannot
import them at load time). Each class exposes ``PRESETS`` (name → settings) and
``resolve_config(config, preset)``. The classic IK baseline is not a network and stays
in the training package.
"""
from ..model import register_architecture
from .masked_fcr import MaskedFCR
from .transformer import EffectorTransformer

register_architecture("transformer", EffectorTransformer)
register_architecture("masked_fcr", MaskedFCR)

BASELINE_ARCHITECTURES = {"transformer": EffectorTransformer, "masked_fcr": MaskedFCR}

__all__ = ["EffectorTransformer", "MaskedFCR", "BASELINE_ARCHITECTURES"]
