"""ProtoRes runtime: learned full-body inverse kinematics served over gRPC.

Layout (each module can be read on its own):

* :mod:`protores.rotations` — batched rotation conversions and their conventions.
* :mod:`protores.skeleton` — the :class:`~protores.skeleton.Skeleton` a model carries.
* :mod:`protores.kinematics` — forward kinematics, mirroring, vertical rotation.
* :mod:`protores.effectors` — effectors as objects and as padded tensor batches.
* :mod:`protores.model` — the ProtoRes network; :mod:`protores.checkpoint` — its files.
* :mod:`protores.solver` — effectors in, pose out (the network, then optional refinement).
* :mod:`protores.service` — the gRPC server; :mod:`protores.client` — its Python client.
* :mod:`protores.cli` — the ``protores`` command.

Convention everywhere: right-handed, Y up, metres, quaternions ``(x, y, z, w)``.
"""

__version__ = "0.1.0"
