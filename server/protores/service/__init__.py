"""The gRPC pose service (``protores serve``), one concept per module, read top to bottom:

* :mod:`.config` — :class:`~.config.ServiceConfig`, the flags and their checks, the port probe.
* :mod:`.auth` — the token interceptor.
* :mod:`.validation` — a decoded ``SolveRequest`` → checked :class:`~protores.effectors.EffectorBatch`
  row, or a message naming the bad effector and field.
* :mod:`.jobs` — wire request → :class:`~.jobs.SolveJob` → response; an error → a gRPC status.
* :mod:`.batching` — ``await batcher.solve(job)``: inline on the loop or queued for the
  worker thread that gathers concurrent requests into one forward pass.
* :mod:`.stream` — one ``SolveStream`` session: latest wins, idle timeout.
* :mod:`.servicer` — the thin ``protores.v1.PoseService`` implementation.
* :mod:`.server` — assembling the grpc.aio server (health, reflection, TLS, limits).
* :mod:`.lifecycle` — one process: one event loop on the main thread, signals, drain.
* :mod:`.command` — the ``protores serve`` command.
* :mod:`.processes` — ``--processes N``: N servers on one port under a supervisor.

Nothing here imports matplotlib, tqdm or the training package; health checking and
reflection are optional (imported only when installed). The protocol's version, type
mapping and message encoding and decoding live in :mod:`protores.wire`, which the
client shares.
"""
