"""Python client of the pose service (``protores.v1``).

    from protores.client import PoseClient, position, look_at

    with PoseClient("127.0.0.1:50051") as client:        # connects and handshakes
        pose = client.solve([position("lHand", (0.3, 1.4, 0.2)),
                             look_at("head", (0.0, 1.6, 2.0), direction=(0, 0, 1))])
        pose.local_rotations      # (J, 4) numpy, quaternions (x, y, z, w)
        pose.global_positions     # (J, 3) numpy, metres

        with client.stream() as drag:                     # live dragging, latest wins
            for x in targets:
                drag.send([position("lHand", (x, 1.4, 0.2))])
            last = drag.wait(drag.last_sent)

Conventions: right-handed, Y up, metres, quaternions ``(x, y, z, w)``. Joints go by
name (a ``str``) or index (an ``int``). Failures raise :class:`ServiceError` (a
:class:`~protores.errors.ProtoresError`) carrying the gRPC status code.
"""
from __future__ import annotations

import collections
import queue
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Iterator, Optional, Tuple, Union

import grpc
import numpy as np

from .effector_json import effector_from_dict, effectors_from_json
from .effector_messages import look_at, position, rotation
from .effectors import Effector
from .errors import ProtoresError
from .skeleton import Skeleton
from .v1 import protores_pb2 as pb
from .v1 import protores_pb2_grpc as pb_grpc
from .wire import PROTOCOL_MAJOR, decode_response, encode_request, skeleton_from_message

__all__ = [
    "PoseClient",
    "DragSession",
    "Pose",
    "ServiceError",
    "position",
    "rotation",
    "look_at",
    "effector_from_dict",
    "effectors_from_json",
]

EffectorLike = Union["pb.Effector", Effector]


class ServiceError(ProtoresError):
    """A call failed; ``code`` is the ``grpc.StatusCode`` (e.g. ``INVALID_ARGUMENT``)."""

    def __init__(self, code: Optional[grpc.StatusCode], message: str):
        super().__init__(message)
        self.code = code


def _service_error(error: grpc.RpcError, what: str) -> ServiceError:
    code = error.code() if hasattr(error, "code") else None
    details = error.details() if hasattr(error, "details") else str(error)
    name = code.name if code is not None else "UNKNOWN"
    return ServiceError(code, f"{what} failed ({name}): {details}")


# ---------------------------------------------------------------- results
@dataclass
class Pose:
    """A solved pose (numpy float32; metres; quaternions ``(x, y, z, w)``).

    ``global_positions``/``global_rotations`` are ``None`` unless asked for.
    """

    sequence: int
    skipped: int
    root_position: np.ndarray  # (3,)
    local_rotations: np.ndarray  # (J, 4)
    global_positions: Optional[np.ndarray]  # (J, 3)
    global_rotations: Optional[np.ndarray]  # (J, 4)
    model_id: str
    solve_seconds: float
    batch_size: int
    refine_iterations: int  # refinement iterations this pose ran (0: none; see the proto)
    unmet_effectors: Tuple[int, ...] = ()  # strict effectors out of reach (indices into the request's)

    @classmethod
    def from_message(cls, message: "pb.SolveResponse") -> "Pose":
        """The pose of a ``SolveResponse`` (:func:`protores.wire.decode_response`)."""
        fields = decode_response(message)
        return cls(**{name: fields[name] for name in cls.__dataclass_fields__ if name in fields})


# ---------------------------------------------------------------- the client
class PoseClient:
    """A connection to a pose server.

    Args:
        address: ``HOST:PORT`` (default ``127.0.0.1:50051``).
        token: sent as ``authorization: Bearer TOKEN`` when given.
        tls_root_cert: PEM bytes or a path to the CA/server certificate; enables TLS.
        timeout: seconds for connecting and for each unary call.
        connect: connect and handshake now (else call :meth:`connect`).
    """

    def __init__(self, address: str = "127.0.0.1:50051", token: Optional[str] = None,
                 tls_root_cert: Union[bytes, str, Path, None] = None, timeout: float = 10.0,
                 connect: bool = True):
        self.address = address
        self.timeout = float(timeout)
        self._metadata = (("authorization", f"Bearer {token}"),) if token else ()
        options = [("grpc.max_receive_message_length", 16 << 20)]
        if tls_root_cert is not None:
            if not isinstance(tls_root_cert, bytes):
                try:
                    tls_root_cert = Path(tls_root_cert).read_bytes()
                except OSError as exc:
                    raise ProtoresError(f"{tls_root_cert}: cannot read the certificate ({exc.strerror})") from None
            credentials = grpc.ssl_channel_credentials(root_certificates=tls_root_cert)
            self._channel = grpc.secure_channel(address, credentials, options=options)
        else:
            self._channel = grpc.insecure_channel(address, options=options)
        self._stub = pb_grpc.PoseServiceStub(self._channel)
        self.info: Optional["pb.ServerInfo"] = None
        self._skeleton: Optional[Skeleton] = None
        self._sequence = 0
        self._lock = threading.Lock()
        if connect:
            self.connect()

    # ------------------------------------------------------------ lifecycle
    def connect(self) -> "pb.ServerInfo":
        """Wait for the channel, then handshake: check the protocol major version."""
        try:
            grpc.channel_ready_future(self._channel).result(timeout=self.timeout)
        except grpc.FutureTimeoutError:
            raise ServiceError(grpc.StatusCode.UNAVAILABLE,
                               f"cannot reach a pose server at {self.address} within {self.timeout:g} s") from None
        info = self._call(self._stub.GetInfo, pb.GetInfoRequest(), "GetInfo")
        if info.protocol_major != PROTOCOL_MAJOR:
            raise ServiceError(None, f"server at {self.address} speaks {info.protocol_version!r}; "
                                     f"this client speaks protores.v1/{PROTOCOL_MAJOR}")
        self.info = info
        return info

    def close(self) -> None:
        self._channel.close()

    def __enter__(self) -> "PoseClient":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _call(self, method, request, what: str):
        try:
            return method(request, timeout=self.timeout, metadata=self._metadata)
        except grpc.RpcError as error:
            raise _service_error(error, what) from None

    def _next_sequence(self) -> int:
        with self._lock:
            self._sequence += 1
            return self._sequence

    # ------------------------------------------------------------ calls
    @property
    def skeleton(self) -> Skeleton:
        """The served model's skeleton (fetched once)."""
        if self._skeleton is None:
            message = self._call(self._stub.GetSkeleton, pb.GetSkeletonRequest(), "GetSkeleton")
            self._skeleton = skeleton_from_message(message)
        return self._skeleton

    def solve(self, effectors: Iterable[EffectorLike], return_global: bool = True,
              refine_iterations: int = 0, sequence: Optional[int] = None, free_feet: bool = False,
              current_pose: Optional[Pose] = None) -> Pose:
        """Solve one pose. ``refine_iterations``: 0 = the server's default
        (``info.default_refine_iterations``), -1 = off, N > 0 = a budget of up to N
        (``protores.refine.RECOMMENDED_REFINE_ITERATIONS`` lands strict effectors).
        ``free_feet`` turns grounding off; ``current_pose`` (a :class:`Pose`, or anything
        with ``root_position`` (3,) and ``local_rotations`` (J, 4)) is the pose on
        screen, refined from so a drag moves as little as its effectors need."""
        seq = self._next_sequence() if sequence is None else int(sequence)
        request = encode_request(effectors, seq, return_global, refine_iterations, free_feet, current_pose)
        return Pose.from_message(self._call(self._stub.Solve, request, "Solve"))

    def stream(self, return_global: bool = True, refine_iterations: int = 0,
               max_unsent: int = 1024, max_unread: int = 256, free_feet: bool = False) -> "DragSession":
        """A live-drag session (latest wins); see :class:`DragSession`."""
        return DragSession(self._stub, self._metadata, return_global, refine_iterations,
                           max_unsent=max_unsent, max_unread=max_unread, free_feet=free_feet)



class DragSession:
    """One ``SolveStream``. ``send`` never blocks; answers arrive in order of sequence.

    The server answers the newest request and skips the ones that went stale while it
    was busy, so ``answered + sum(pose.skipped) + dropped == sent`` once the session is
    closed. Nothing here grows without bound during a long drag:

    * requests the transport has not taken yet (a stalled connection) are latest-wins
      too: beyond ``max_unsent`` the oldest is dropped before it is sent (``dropped``);
    * answers nobody reads with :meth:`get` are kept up to ``max_unread``, oldest
      discarded first; :attr:`latest` and :meth:`wait` always see the newest.

    Use as a context manager, or call :meth:`close`.
    """

    def __init__(self, stub, metadata, return_global: bool, refine_iterations: int,
                 max_unsent: int = 1024, max_unread: int = 256, free_feet: bool = False):
        if max_unsent < 1 or max_unread < 1:
            raise ValueError("max_unsent and max_unread must be >= 1")
        self._options = (bool(return_global), int(refine_iterations), bool(free_feet))
        self._max_unsent = int(max_unsent)
        self._unsent: "collections.deque" = collections.deque()
        self._unread: "collections.deque" = collections.deque(maxlen=int(max_unread))
        self._closing = False
        self._cond = threading.Condition()
        self.last_sent = 0
        self.latest: Optional[Pose] = None
        self.sent = 0
        self.dropped = 0  # requests dropped unsent because newer ones were waiting
        self.answered = 0
        self.skipped = 0
        self.error: Optional[ServiceError] = None
        self._finished = False
        self._call = stub.SolveStream(self._request_iterator(), metadata=metadata)
        self._reader = threading.Thread(target=self._read, name="protores-drag", daemon=True)
        self._reader.start()

    def _request_iterator(self) -> Iterator["pb.SolveRequest"]:
        while True:
            with self._cond:
                self._cond.wait_for(lambda: self._unsent or self._closing)
                if not self._unsent:  # closing, everything sent
                    return
                request = self._unsent.popleft()
            yield request

    def _read(self) -> None:
        try:
            for message in self._call:
                pose = Pose.from_message(message)
                with self._cond:
                    self.latest = pose
                    self.answered += 1
                    self.skipped += pose.skipped
                    self._unread.append(pose)
                    self._cond.notify_all()
        except grpc.RpcError as error:
            if error.code() != grpc.StatusCode.CANCELLED:
                self.error = _service_error(error, "SolveStream")
        finally:
            with self._cond:
                self._finished = True
                self._cond.notify_all()

    def send(self, effectors: Iterable[EffectorLike], current_pose: Optional[Pose] = None) -> int:
        """Queue a request with the next sequence number; returns that number.
        ``current_pose``: the pose on screen (e.g. :attr:`latest`), see :meth:`PoseClient.solve`."""
        with self._cond:
            if self._closing:
                raise ServiceError(grpc.StatusCode.FAILED_PRECONDITION, "send after close")
            self.last_sent += 1
            self.sent += 1
            self._unsent.append(encode_request(effectors, self.last_sent, *self._options, current_pose=current_pose))
            if len(self._unsent) > self._max_unsent:
                self._unsent.popleft()
                self.dropped += 1
            self._cond.notify_all()
            return self.last_sent

    def wait(self, sequence: int, timeout: Optional[float] = 10.0) -> Pose:
        """Block until an answer for ``sequence`` or a later request arrives; return it."""
        with self._cond:
            ok = self._cond.wait_for(
                lambda: (self.latest is not None and self.latest.sequence >= sequence) or self._finished,
                timeout)
            if self.error is not None:
                raise self.error
            if not ok or self.latest is None or self.latest.sequence < sequence:
                raise ServiceError(grpc.StatusCode.DEADLINE_EXCEEDED,
                                   f"no answer for sequence {sequence} within {timeout} s")
            return self.latest

    def get(self, timeout: Optional[float] = None) -> Optional[Pose]:
        """The next unread answer in order (``None`` once the stream has ended and every
        answer was read). Raises ``queue.Empty`` if none comes within ``timeout``."""
        with self._cond:
            if not self._cond.wait_for(lambda: self._unread or self._finished, timeout):
                raise queue.Empty
            if self._unread:
                return self._unread.popleft()
            if self.error is not None:
                raise self.error
            return None

    def __iter__(self) -> Iterator[Pose]:
        while True:
            pose = self.get()
            if pose is None:
                return
            yield pose

    def close(self, timeout: Optional[float] = 10.0) -> None:
        """Half-close: the server answers what is pending, then the stream ends."""
        with self._cond:
            self._closing = True
            self._cond.notify_all()
        self._reader.join(timeout)
        if self._reader.is_alive():
            self._call.cancel()
        if self.error is not None:
            raise self.error

    def cancel(self) -> None:
        self._call.cancel()

    def __enter__(self) -> "DragSession":
        return self

    def __exit__(self, exc_type, *exc) -> None:
        if exc_type is None:
            self.close()
        else:
            self.cancel()
