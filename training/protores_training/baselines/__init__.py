"""Baselines the paper compares ProtoRes against.

* :mod:`.classic_ik` — a non-learned iterative IK solver (FinalIK's role; not a network).

The two learned baselines, the Transformer (``"transformer"``) and Masked-FCR
(``"masked_fcr"``), are networks the server can load, so they live in the runtime:
:mod:`protores.networks`. ``protores train --arch`` and checkpoints find them by name
through :func:`protores.networks.find_architecture`.
"""
