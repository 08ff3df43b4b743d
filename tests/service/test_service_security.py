"""Token and TLS paths of a real server process."""
from __future__ import annotations

import signal

import grpc
import pytest

from protores.client import PoseClient, ServiceError, position
from protores.v1 import protores_pb2 as pb
from protores.v1 import protores_pb2_grpc as pb_grpc

from service_support import self_signed_certificate

pytestmark = pytest.mark.service

TOKEN = "s3cret-token"


@pytest.fixture(scope="module")
def token_server(serve):
    proc = serve("--token", TOKEN, "--default-refine-iterations", "2")
    yield proc
    proc.process.send_signal(signal.SIGINT)  # Ctrl-C stops it as cleanly as SIGTERM
    assert proc.process.wait(20) == 0


def test_right_token_is_served(token_server):
    with PoseClient(token_server.address, token=TOKEN) as client:
        pose = client.solve([position(0, (0.0, 1.0, 0.0))])
        assert pose.local_rotations.shape[1] == 4
        # started with --refine-iterations 2 (the old name of --default-refine-iterations):
        # that is what 0 means here; the pose ran up to 2
        assert client.info.default_refine_iterations == 2 and 1 <= pose.refine_iterations <= 2
        assert client.solve([position(0, (0.0, 1.0, 0.0))], refine_iterations=-1).refine_iterations == 0


@pytest.mark.parametrize("token", [None, "wrong", TOKEN + "x"])
def test_missing_or_wrong_token_is_unauthenticated(token_server, token):
    with pytest.raises(ServiceError) as caught:
        PoseClient(token_server.address, token=token)  # the handshake is the first call
    assert caught.value.code == grpc.StatusCode.UNAUTHENTICATED


def test_streams_need_the_token_too(token_server):
    with grpc.insecure_channel(token_server.address) as channel:
        stub = pb_grpc.PoseServiceStub(channel)
        request = pb.SolveRequest(effectors=[pb.Effector(joint_index=0, type=pb.EFFECTOR_TYPE_POSITION,
                                                         target_position=pb.Vec3(y=1.0))])
        with pytest.raises(grpc.RpcError) as caught:
            list(stub.SolveStream(iter([request]), timeout=10))
        assert caught.value.code() == grpc.StatusCode.UNAUTHENTICATED
        ok = list(stub.SolveStream(iter([request]), timeout=10,
                                   metadata=(("authorization", f"Bearer {TOKEN}"),)))
        assert len(ok) == 1


def test_health_is_open_without_the_token(token_server):
    health_pb2 = pytest.importorskip("grpc_health.v1.health_pb2")
    health_pb2_grpc = pytest.importorskip("grpc_health.v1.health_pb2_grpc")
    with grpc.insecure_channel(token_server.address) as channel:
        reply = health_pb2_grpc.HealthStub(channel).Check(health_pb2.HealthCheckRequest(), timeout=10)
        assert reply.status == health_pb2.HealthCheckResponse.SERVING


@pytest.fixture(scope="module")
def tls_server(serve, tmp_path_factory):
    files = self_signed_certificate(tmp_path_factory.mktemp("tls"))
    if files is None:
        pytest.skip("no openssl CLI to make a test certificate")
    cert, key = files
    return serve("--tls-cert", str(cert), "--tls-key", str(key)), cert


def test_tls_client_with_the_certificate_is_served(tls_server):
    proc, cert = tls_server
    with PoseClient(proc.address, tls_root_cert=cert) as client:
        assert client.info.protocol_major == 1
        assert client.solve([position(0, (0.0, 1.0, 0.0))]).root_position.shape == (3,)


def test_plaintext_client_cannot_talk_to_a_tls_server(tls_server):
    proc, _ = tls_server
    with pytest.raises(ServiceError) as caught:
        PoseClient(proc.address, timeout=1)
    assert caught.value.code == grpc.StatusCode.UNAVAILABLE
