"""Configuration that fails closed: tokens, exposure, TLS pairs, bad weights, early signals."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading

import grpc
import pytest
import torch

from protores.checkpoint import load_checkpoint, save_checkpoint
from protores.v1 import protores_pb2 as pb
from protores.v1 import protores_pb2_grpc as pb_grpc

from service_support import REPO, self_signed_certificate, shipped_checkpoint

pytestmark = pytest.mark.service

TOKEN = "s3cret-token"
REQUEST = pb.SolveRequest(effectors=[pb.Effector(joint_index=0, type=pb.EFFECTOR_TYPE_POSITION,
                                                 target_position=pb.Vec3(y=1.0))])


def _serve_until_exit(args, env_extra=None, timeout=60):
    """Runs ``protores serve ARGS`` expecting it to refuse to start; returns (code, stdout, stderr)."""
    env = dict(os.environ, PYTHONUNBUFFERED="1", OMP_NUM_THREADS="1")
    env.pop("PROTORES_TOKEN", None)
    env.update(env_extra or {})
    try:
        proc = subprocess.run([sys.executable, "-m", "protores.cli", "serve", "--port", "0", *args],
                              capture_output=True, text=True, env=env, cwd=str(REPO), timeout=timeout)
    except subprocess.TimeoutExpired as exc:
        pytest.fail(f"the server started and kept serving instead of refusing: {exc.stderr!r}")
    return proc.returncode, proc.stdout, proc.stderr


def test_an_empty_token_in_the_environment_refuses_to_start():
    code, out, err = _serve_until_exit([], {"PROTORES_TOKEN": ""})
    assert code == 2 and out == ""
    assert "token is empty" in err and "PROTORES_TOKEN" in err and "Traceback" not in err


def test_the_bearer_scheme_is_case_insensitive_and_the_token_is_not(serve):
    proc = serve("--token", TOKEN)
    try:
        with grpc.insecure_channel(proc.address) as channel:
            stub = pb_grpc.PoseServiceStub(channel)
            for value in (f"Bearer {TOKEN}", f"bearer {TOKEN}", f"BEARER {TOKEN}", f"bEaReR  {TOKEN} "):
                assert stub.Solve(REQUEST, timeout=20, metadata=(("authorization", value),)).local_rotations
            for value in (f"Bearer {TOKEN.upper()}", f"Basic {TOKEN}", TOKEN, f"Bearer{TOKEN}", "bearer"):
                with pytest.raises(grpc.RpcError) as caught:
                    stub.Solve(REQUEST, timeout=20, metadata=(("authorization", value),))
                assert caught.value.code() == grpc.StatusCode.UNAUTHENTICATED, value
    finally:
        assert proc.stop() == 0


def test_serving_every_interface_without_token_or_tls_warns(serve):
    exposed = serve("--host", "0.0.0.0")
    try:
        warning = exposed.stderr_text()
    finally:
        assert exposed.stop() == 0
    assert "WARNING" in warning and "without --token or TLS" in warning
    local = serve()
    try:
        assert "WARNING" not in local.stderr_text()
    finally:
        assert local.stop() == 0


@pytest.fixture(scope="module")
def two_certificates(tmp_path_factory):
    first = self_signed_certificate(tmp_path_factory.mktemp("tls-a"))
    second = self_signed_certificate(tmp_path_factory.mktemp("tls-b"))
    if first is None or second is None:
        pytest.skip("no openssl CLI to make test certificates")
    return first, second


def test_a_key_of_another_certificate_is_named(two_certificates):
    (cert_a, _), (_, key_b) = two_certificates
    code, out, err = _serve_until_exit(["--tls-cert", str(cert_a), "--tls-key", str(key_b)])
    assert code == 2 and out == ""
    assert "does not belong to --tls-cert" in err and "address in use" not in err


def test_swapped_certificate_and_key_are_named(two_certificates):
    (cert_a, key_a), _ = two_certificates
    code, out, err = _serve_until_exit(["--tls-cert", str(key_a), "--tls-key", str(cert_a)])
    assert code == 2 and out == ""
    assert "not a usable certificate and key" in err and "address in use" not in err


def _scaled_checkpoint(tmp_path, factor: float):
    model, meta = load_checkpoint(shipped_checkpoint().with_suffix(""))
    with torch.no_grad():
        for parameter in model.parameters():
            parameter.mul_(factor)
    path = tmp_path / "diverged"
    meta = {k: v for k, v in meta.items() if k != "weights_sha256"}
    save_checkpoint(path, model, meta)
    return path.with_suffix(".pt")


def test_a_checkpoint_with_nan_weights_is_refused_at_load(tmp_path):
    code, out, err = _serve_until_exit(["--checkpoint", str(_scaled_checkpoint(tmp_path, float("nan")))])
    assert code == 2 and out == ""
    assert "non-finite" in err and "diverged.pt" in err


def test_a_checkpoint_whose_answers_overflow_is_refused(tmp_path):
    # Finite weights (x 1e30) whose answers are not: the warm-up solve catches them.
    code, out, err = _serve_until_exit(["--checkpoint", str(_scaled_checkpoint(tmp_path, 1e30))])
    assert code == 2 and out == ""
    assert "warm-up" in err and "non-finite" in err


def test_sigterm_while_the_model_loads_exits_zero():
    env = dict(os.environ, PYTHONUNBUFFERED="1", OMP_NUM_THREADS="1")
    env.pop("PROTORES_TOKEN", None)
    proc = subprocess.Popen([sys.executable, "-m", "protores.cli", "serve", "--port", "0", "--threads", "1"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, cwd=str(REPO))
    lines = []
    loading = threading.Event()

    def read_stderr():
        for line in proc.stderr:
            lines.append(line)
            if "loading the model" in line:
                loading.set()

    reader = threading.Thread(target=read_stderr, daemon=True)
    reader.start()
    try:
        assert loading.wait(60), "the server never said it loads the model: " + "".join(lines)
        proc.send_signal(signal.SIGTERM)
        code = proc.wait(30)
        reader.join(10)
    finally:
        if proc.poll() is None:
            proc.kill()
    err = "".join(lines)
    assert code == 0, err
    assert "stopped" in err
