"""The gRPC pose service (``protores serve``).

* :mod:`.validation` — wire requests → checked :class:`~protores.effectors.EffectorBatch`
  rows, or a message naming the bad effector and field.
* :mod:`.batching` — the worker that gathers concurrent requests into one forward pass.
* :mod:`.servicer` — the ``protores.v1.PoseService`` implementation, latest-wins
  streams and the token check.
* :mod:`.server` — assembling the gRPC server (health, reflection, TLS, limits) and the
  ``protores serve`` command.

Nothing here imports matplotlib, tqdm or the training package; health checking and
reflection are optional (imported only when installed). The protocol's version, type
mapping and message conversion live in :mod:`protores.wire`, which the client shares.
"""
