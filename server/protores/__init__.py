"""ProtoRes runtime: learned full-body inverse kinematics served over gRPC.

Layout (each module can be read on its own):

* :mod:`protores.rotations` — batched rotation conversions and their conventions.
* :mod:`protores.skeleton` — the :class:`~protores.skeleton.Skeleton` a model carries.
* :mod:`protores.kinematics` — forward kinematics, mirroring, vertical rotation.
* :mod:`protores.effectors` — effectors as objects and as padded tensor batches.
* :mod:`protores.networks` — the ProtoRes network, the paper's baselines, their shared
  blocks and the architecture registry; :mod:`protores.checkpoint` — their files.
* :mod:`protores.solver` — effectors in, pose out (the network, then optional refinement).
* :mod:`protores.wire` — the wire protocol's version and message conversion;
  :mod:`protores.service` — the gRPC server; :mod:`protores.client` — its Python client.
* :mod:`protores.cli` — the ``protores`` command (other packages add commands through
  the ``protores.commands`` entry-point group).

Convention everywhere: right-handed, Y up, metres, quaternions ``(x, y, z, w)``.
The runtime never imports the training package; training builds on the runtime.
"""

__version__ = "0.1.0"
