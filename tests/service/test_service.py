"""End to end: a real ``protores serve`` process with the shipped model, on loopback."""
from __future__ import annotations

import math
import threading

import grpc
import numpy as np
import pytest
import torch
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from protores.client import PoseClient, ServiceError, look_at, position, rotation
from protores.effectors import LOOK_AT, POSITION, ROTATION, Effector, EffectorBatch
from protores.kinematics import forward_kinematics
from protores.rotations import quaternion_to_matrix
from protores.v1 import protores_pb2 as pb
from protores.v1 import protores_pb2_grpc as pb_grpc


pytestmark = pytest.mark.service


@pytest.fixture(scope="module")
def server(serve):
    return serve()


@pytest.fixture(scope="module")
def solver(shipped_solver):
    return shipped_solver


@pytest.fixture(scope="module")
def client(server):
    with PoseClient(server.address) as c:
        yield c


def _clients_at_once(server, count, work):
    """``work(k, client)`` for ``k < count``, each on its own thread with its own
    connection, all released together; their results in order (any error fails)."""
    results, errors = [None] * count, []
    barrier = threading.Barrier(count)

    def run(k):
        try:
            with PoseClient(server.address) as client:
                barrier.wait(timeout=30)
                results[k] = work(k, client)
        except Exception as exc:  # reported below
            errors.append(exc)

    threads = [threading.Thread(target=run, args=(k,)) for k in range(count)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(60)
    assert not errors, errors
    assert all(result is not None for result in results), "a client did not finish"
    return results


@pytest.fixture(scope="module")
def stub(server):
    channel = grpc.insecure_channel(server.address)
    yield pb_grpc.PoseServiceStub(channel)
    channel.close()


def _names(solver):
    return solver.skeleton.names


def _example(solver, shift=0.0):
    """A plausible request on the served skeleton: both hands, head look-at, hip rotation."""
    names = _names(solver)
    skeleton = solver.skeleton
    rest = forward_kinematics(torch.eye(3).expand(skeleton.num_joints, 3, 3).double(),
                              torch.tensor(skeleton.offsets[0]), skeleton.offsets, skeleton.parents)[1]
    hand_l, hand_r, head, hip = names.index(_pick(names, "lHand", "LeftHand")), \
        names.index(_pick(names, "rHand", "RightHand")), names.index(_pick(names, "head", "Head")), 0
    runtime = [
        Effector(hand_l, POSITION, position=(rest[hand_l] + torch.tensor([shift, 0.1, 0.2])).tolist()),
        Effector(hand_r, POSITION, position=(rest[hand_r] + torch.tensor([0.0, -0.1, shift])).tolist(),
                 tolerance=0.01),
        Effector(head, LOOK_AT, target=(rest[head] + torch.tensor([0.0, 0.0, 2.0])).tolist(),
                 direction=[0.0, 0.0, 1.0]),
        Effector(hip, ROTATION, rotation=[0.0, math.sin(0.2 + shift), 0.0, math.cos(0.2 + shift)], weight=0.5),
    ]
    wire = [
        position(names[hand_l], runtime[0].position),
        position(names[hand_r], runtime[1].position, tolerance=0.01),
        look_at(names[head], runtime[2].target, direction=(0.0, 0.0, 1.0)),
        rotation(hip, runtime[3].rotation, weight=0.5),
    ]
    return runtime, wire


def _pick(names, *candidates):
    for name in candidates:
        if name in names:
            return name
    raise AssertionError(f"none of {candidates} in {names}")


def test_handshake_reports_the_model(client, solver):
    info = client.info
    assert info.protocol_version == "protores.v1/1" and info.protocol_major == 1
    assert info.model_id == solver.model_id
    assert list(info.joint_names) == solver.skeleton.names
    assert info.max_effectors == 64
    assert client.skeleton == solver.skeleton


def test_unary_solve_matches_the_in_process_solver(client, solver):
    runtime, wire = _example(solver)
    pose = client.solve(wire, return_global=True)
    expected = solver.solve(EffectorBatch.from_effectors([runtime]))
    j = solver.skeleton.num_joints
    assert pose.local_rotations.shape == (j, 4) and pose.global_positions.shape == (j, 3)
    np.testing.assert_allclose(pose.root_position, expected.root_positions[0].numpy(), atol=1e-4)
    # q and -q are one rotation: compare matrices
    got = quaternion_to_matrix(torch.from_numpy(pose.local_rotations).double())
    want = quaternion_to_matrix(expected.local_rotations[0].double())
    np.testing.assert_allclose(got.numpy(), want.numpy(), atol=1e-4)
    np.testing.assert_allclose(pose.global_positions, expected.global_positions[0].numpy(), atol=1e-4)
    assert pose.model_id == solver.model_id and pose.batch_size == 1 and pose.solve_seconds > 0


def test_fk_of_returned_rotations_is_the_returned_global_pose(client, solver):
    _, wire = _example(solver, shift=0.1)
    pose = client.solve(wire, return_global=True)
    np.testing.assert_allclose(np.linalg.norm(pose.local_rotations, axis=1), 1.0, atol=1e-5)
    skeleton = client.skeleton
    local = quaternion_to_matrix(torch.from_numpy(pose.local_rotations).double())
    rotations, positions = forward_kinematics(local, torch.from_numpy(pose.root_position).double(),
                                              skeleton.offsets, skeleton.parents)
    np.testing.assert_allclose(positions.numpy(), pose.global_positions, atol=1e-4)
    given_global = quaternion_to_matrix(torch.from_numpy(pose.global_rotations).double())
    np.testing.assert_allclose(rotations.numpy(), given_global.numpy(), atol=1e-4)


def test_return_global_off_sends_only_the_local_pose(client, solver):
    _, wire = _example(solver)
    pose = client.solve(wire, return_global=False)
    assert pose.global_positions is None and pose.global_rotations is None
    assert pose.local_rotations.shape == (solver.skeleton.num_joints, 4)


def test_names_and_indices_and_quaternion_scale_give_one_answer(client, solver):
    names = _names(solver)
    q = np.array([0.1, 0.3, -0.2, 0.9])
    by_name = client.solve([position(names[-1], (0.2, 0.1, 0.3)), rotation(names[0], q)])
    by_index = client.solve([position(len(names) - 1, (0.2, 0.1, 0.3)), rotation(0, 3.0 * q)])
    np.testing.assert_allclose(by_name.global_positions, by_index.global_positions, atol=1e-5)
    different = client.solve([position(len(names) - 1, (0.2, 0.1, 0.9)), rotation(0, q)])
    assert np.abs(different.global_positions - by_name.global_positions).max() > 1e-3


def test_stream_latest_wins(client, solver):
    runtime_wire = [_example(solver, shift=0.002 * k)[1] for k in range(200)]
    with client.stream(return_global=False) as drag:
        for wire in runtime_wire:
            drag.send(wire)  # all 200 at once: far faster than one solve each
    answers = []
    while True:
        pose = drag.get(timeout=30)
        if pose is None:
            break
        answers.append(pose)
    assert drag.dropped == 0, "the client sent every request: the server did the skipping"
    sequences = [p.sequence for p in answers]
    assert sequences[-1] == 200, "the newest request must be answered"
    assert all(a < b for a, b in zip(sequences, sequences[1:])), "answered sequence numbers only increase"
    assert len(answers) + sum(p.skipped for p in answers) == 200
    assert sum(p.skipped for p in answers) > 0, "requests fired faster than solved must be skipped"
    # each response's skipped count is exactly the gap to the previous answered sequence
    previous = 0
    for pose in answers:
        assert pose.skipped == pose.sequence - previous - 1
        previous = pose.sequence
    last = client.solve(runtime_wire[-1], return_global=False)
    np.testing.assert_allclose(answers[-1].local_rotations, last.local_rotations, atol=1e-4)


def test_stream_answers_each_request_when_paced(client, solver):
    _, wire = _example(solver)
    with client.stream() as drag:
        for k in range(5):
            seq = drag.send(wire)
            pose = drag.wait(seq, timeout=20)
            assert pose.sequence == seq and pose.skipped == 0
            assert pose.global_positions.shape == (solver.skeleton.num_joints, 3)


def test_stream_keeps_only_the_newest_unread_answers(client, solver):
    _, wire = _example(solver)
    with client.stream(return_global=False, max_unread=3) as drag:
        for _ in range(8):
            drag.wait(drag.send(wire), timeout=20)  # paced: every request is answered
    assert drag.answered == 8 and drag.latest.sequence == 8
    unread = []
    while True:
        pose = drag.get(timeout=5)
        if pose is None:
            break
        unread.append(pose.sequence)
    assert unread == [6, 7, 8], "answers nobody read are capped, oldest discarded first"


class _StalledTransport:
    """The real stub, but the stream's requests are only taken once ``gate`` opens: what
    a client sees when its connection stalls."""

    def __init__(self, stub, gate: threading.Event):
        self._stub, self._gate = stub, gate

    def SolveStream(self, requests, metadata=None):
        def taken_late():
            self._gate.wait(30)
            yield from requests

        return self._stub.SolveStream(taken_late(), metadata=metadata)


def test_stream_drops_the_oldest_unsent_requests_while_the_transport_stalls(stub, solver):
    from protores.client import DragSession

    _, wire = _example(solver)
    gate = threading.Event()
    drag = DragSession(_StalledTransport(stub, gate), None, False, 0, max_unsent=4)
    for _ in range(10):
        drag.send(wire)
    assert drag.dropped == 6, "at most max_unsent requests wait unsent"
    gate.set()
    drag.close(timeout=30)
    answers = list(drag)
    assert answers[-1].sequence == 10, "the newest request is still answered"
    assert all(p.sequence >= 7 for p in answers)
    assert drag.answered + drag.skipped + drag.dropped == 10
    with pytest.raises(ServiceError, match="send after close"):
        drag.send(wire)


def test_sixteen_concurrent_clients_get_their_own_answers(server, solver):
    requests = [_example(solver, shift=0.01 * k) for k in range(16)]
    expected = solver.solve(EffectorBatch.from_effectors([r for r, _ in requests]))
    results = _clients_at_once(server, 16, lambda k, c: [c.solve(requests[k][1]) for _ in range(5)])
    for k in range(16):
        for pose in results[k]:
            np.testing.assert_allclose(pose.global_positions, expected.global_positions[k].numpy(), atol=1e-4)
    assert max(p.batch_size for poses in results for p in poses) > 1, "concurrent calls should share passes"


def _eff(**kw):
    kw.setdefault("joint_index", 0)
    kw.setdefault("type", pb.EFFECTOR_TYPE_POSITION)
    if kw["type"] in (pb.EFFECTOR_TYPE_POSITION, pb.EFFECTOR_TYPE_LOOK_AT):
        kw.setdefault("target_position", pb.Vec3(x=0.0, y=1.0, z=0.0))
    if kw["type"] == pb.EFFECTOR_TYPE_ROTATION:
        kw.setdefault("rotation", pb.Quaternion(w=1.0))
    if kw["type"] == pb.EFFECTOR_TYPE_LOOK_AT:
        kw.setdefault("look_at_direction", pb.Vec3(z=1.0))
    for name in [k for k, v in kw.items() if v is None]:
        del kw[name]
    return pb.Effector(**kw)


GOOD = _eff()
NAN, INF = float("nan"), float("inf")
BAD_REQUESTS = {
    "empty effector list": (pb.SolveRequest(), "effectors: empty"),
    "unknown joint name": (pb.SolveRequest(effectors=[GOOD, _eff(joint_index=None, joint_name="tail")]),
                           "effectors[1].joint_name: unknown joint 'tail'"),
    "joint index out of range": (pb.SolveRequest(effectors=[_eff(joint_index=999)]),
                                 "effectors[0].joint_index: 999 is out of range"),
    "no joint": (pb.SolveRequest(effectors=[pb.Effector(type=pb.EFFECTOR_TYPE_POSITION,
                                                        target_position=pb.Vec3())]), "effectors[0].joint"),
    "NaN position": (pb.SolveRequest(effectors=[GOOD, _eff(target_position=pb.Vec3(x=NAN))]),
                     "effectors[1].target_position.x: nan is not a finite number"),
    "infinite rotation": (pb.SolveRequest(effectors=[_eff(type=pb.EFFECTOR_TYPE_ROTATION,
                                                          rotation=pb.Quaternion(w=INF))]),
                          "effectors[0].rotation.w: inf is not a finite number"),
    "huge coordinate": (pb.SolveRequest(effectors=[_eff(target_position=pb.Vec3(y=1e9))]),
                        "effectors[0].target_position.y"),
    "zero quaternion": (pb.SolveRequest(effectors=[GOOD, GOOD, GOOD, _eff(type=pb.EFFECTOR_TYPE_ROTATION,
                                                                          rotation=pb.Quaternion())]),
                        "effectors[3].rotation: zero quaternion"),
    "zero look-at direction": (pb.SolveRequest(effectors=[_eff(type=pb.EFFECTOR_TYPE_LOOK_AT,
                                                               look_at_direction=pb.Vec3())]),
                               "effectors[0].look_at_direction: zero look-at direction"),
    "negative tolerance": (pb.SolveRequest(effectors=[_eff(tolerance=-0.1)]), "effectors[0].tolerance"),
    "negative weight": (pb.SolveRequest(effectors=[GOOD, _eff(weight=-1.0)]), "effectors[1].weight"),
    "NaN weight": (pb.SolveRequest(effectors=[_eff(weight=NAN)]), "effectors[0].weight"),
    "all weights zero": (pb.SolveRequest(effectors=[_eff(weight=0.0)]), "every weight is 0"),
    "too many effectors": (pb.SolveRequest(effectors=[GOOD] * 65), "effectors: 65 effectors; the limit is 64"),
    "unspecified type": (pb.SolveRequest(effectors=[pb.Effector(joint_index=0, target_position=pb.Vec3())]),
                         "effectors[0].type"),
    "unknown type value": (pb.SolveRequest(effectors=[pb.Effector(joint_index=0, type=9)]), "effectors[0].type"),
    "missing target": (pb.SolveRequest(effectors=[pb.Effector(joint_index=0, type=pb.EFFECTOR_TYPE_POSITION)]),
                       "effectors[0].target_position: required"),
    "missing rotation": (pb.SolveRequest(effectors=[pb.Effector(joint_index=0, type=pb.EFFECTOR_TYPE_ROTATION)]),
                         "effectors[0].rotation: required"),
    "bad refine option": (pb.SolveRequest(effectors=[GOOD], options=pb.SolveOptions(refine_iterations=-3)),
                          "options.refine_iterations"),
}


@pytest.mark.parametrize("case", sorted(BAD_REQUESTS))
def test_bad_input_is_invalid_argument_and_the_server_keeps_serving(stub, server, case):
    request, message = BAD_REQUESTS[case]
    with pytest.raises(grpc.RpcError) as caught:
        stub.Solve(request, timeout=10)
    assert caught.value.code() == grpc.StatusCode.INVALID_ARGUMENT
    assert message in caught.value.details()
    assert len(stub.Solve(pb.SolveRequest(effectors=[GOOD]), timeout=10).local_rotations) > 0
    assert server.alive()


def test_bad_input_ends_a_stream_with_invalid_argument(stub):
    bad, _ = BAD_REQUESTS["zero quaternion"]
    responses = stub.SolveStream(iter([pb.SolveRequest(sequence=1, effectors=[GOOD]),
                                       pb.SolveRequest(sequence=2, effectors=bad.effectors)]), timeout=20)
    with pytest.raises(grpc.RpcError) as caught:
        list(responses)
    assert caught.value.code() == grpc.StatusCode.INVALID_ARGUMENT
    assert "request sequence 2: effectors[3].rotation: zero quaternion" in caught.value.details()


def test_undecodable_bytes_and_oversized_requests_are_refused(server, stub):
    channel = grpc.insecure_channel(server.address)
    raw = channel.unary_unary("/protores.v1.PoseService/Solve")  # bytes in, bytes out
    with pytest.raises(grpc.RpcError) as caught:
        raw(b"\xff\xff\xff\xff\x0f", timeout=10)
    assert caught.value.code() == grpc.StatusCode.INVALID_ARGUMENT
    with pytest.raises(grpc.RpcError) as caught:
        stub.Solve(pb.SolveRequest(effectors=[_eff(joint_index=None, joint_name="x" * (2 << 20))]), timeout=10)
    assert caught.value.code() == grpc.StatusCode.RESOURCE_EXHAUSTED
    channel.close()
    assert len(stub.Solve(pb.SolveRequest(effectors=[GOOD]), timeout=10).local_rotations) > 0


_floats = st.one_of(st.floats(allow_nan=True, allow_infinity=True, width=32),
                    st.sampled_from([0.0, -0.0, 1.0, -1.0, 1e-7, 3e38]))
_vec3 = st.builds(pb.Vec3, x=_floats, y=_floats, z=_floats)
_quat = st.builds(pb.Quaternion, x=_floats, y=_floats, z=_floats, w=_floats)


@st.composite
def _fuzz_effector(draw):
    fields = {}
    joint = draw(st.sampled_from(["index", "name", "none"]))
    if joint == "index":
        fields["joint_index"] = draw(st.integers(0, 2 ** 32 - 1) | st.integers(0, 30))
    elif joint == "name":
        fields["joint_name"] = draw(st.text(max_size=12) | st.sampled_from(["hip", "head", "lHand", "Hips"]))
    fields["type"] = draw(st.integers(-3, 6))
    for name, strategy in (("target_position", _vec3), ("rotation", _quat), ("look_at_direction", _vec3)):
        if draw(st.booleans()):
            fields[name] = draw(strategy)
    fields["tolerance"] = draw(_floats)
    if draw(st.booleans()):
        fields["weight"] = draw(_floats)
    return pb.Effector(**fields)


_options = st.builds(pb.SolveOptions, return_global=st.booleans(),
                     refine_iterations=st.sampled_from([-(2 ** 31), -2, -1, 0, 1, 3]))
_random_request = st.builds(
    pb.SolveRequest,
    sequence=st.integers(0, 2 ** 64 - 1),
    effectors=st.lists(_fuzz_effector(), max_size=70),
    options=_options,
)
_sane = st.floats(-3.0, 3.0, width=32)


@st.composite
def _plausible_effector(draw):
    """A valid effector (joint 0..18 of the CMU rig, finite values, non-zero vectors)."""
    kind = draw(st.sampled_from([pb.EFFECTOR_TYPE_POSITION, pb.EFFECTOR_TYPE_ROTATION, pb.EFFECTOR_TYPE_LOOK_AT]))
    fields = {"joint_index": draw(st.integers(0, 18)), "type": kind,
              "tolerance": draw(st.sampled_from([0.0, 0.01, 0.1])), "weight": draw(st.sampled_from([0.5, 1.0, 2.0]))}
    if kind != pb.EFFECTOR_TYPE_ROTATION:
        fields["target_position"] = pb.Vec3(x=draw(_sane), y=draw(_sane), z=draw(_sane))
    if kind == pb.EFFECTOR_TYPE_ROTATION:
        fields["rotation"] = pb.Quaternion(x=draw(_sane), y=draw(_sane), z=draw(_sane), w=draw(st.floats(0.5, 2.0)))
    if kind == pb.EFFECTOR_TYPE_LOOK_AT:
        fields["look_at_direction"] = pb.Vec3(x=draw(_sane), y=draw(_sane), z=draw(st.floats(0.5, 2.0)))
    return pb.Effector(**fields)


@st.composite
def _nearly_valid_request(draw):
    """Valid effectors, then maybe one field of one of them replaced by garbage."""
    effectors = draw(st.lists(_plausible_effector(), min_size=1, max_size=20))
    if draw(st.booleans()):
        victim = effectors[draw(st.integers(0, len(effectors) - 1))]
        corrupt = draw(_fuzz_effector())
        field = draw(st.sampled_from(["joint", "type", "target_position", "rotation", "look_at_direction",
                                      "tolerance", "weight"]))
        if field == "joint":
            victim.ClearField("joint_index")
            if corrupt.WhichOneof("joint") == "joint_name":
                victim.joint_name = corrupt.joint_name
            elif corrupt.WhichOneof("joint") == "joint_index":
                victim.joint_index = corrupt.joint_index
        elif field in ("target_position", "rotation", "look_at_direction", "weight"):
            victim.ClearField(field)
            if corrupt.HasField(field):
                getattr(victim, field).CopyFrom(getattr(corrupt, field)) if field != "weight" \
                    else setattr(victim, "weight", corrupt.weight)
        else:
            setattr(victim, field, getattr(corrupt, field))
    return pb.SolveRequest(sequence=draw(st.integers(0, 2 ** 64 - 1)), effectors=effectors, options=draw(_options))


_fuzz_request = st.one_of(_random_request, _nearly_valid_request())


@settings(max_examples=80, deadline=None, suppress_health_check=list(HealthCheck))
@given(request=_fuzz_request)
def test_fuzzed_requests_never_break_the_server(stub, server, request):
    try:
        response = stub.Solve(request, timeout=20)
    except grpc.RpcError as error:
        assert error.code() == grpc.StatusCode.INVALID_ARGUMENT, (error.code(), error.details())
    else:
        assert np.isfinite(np.asarray(response.local_rotations)).all()
    assert server.alive()


@settings(max_examples=40, deadline=None, suppress_health_check=list(HealthCheck))
@given(data=st.binary(max_size=200))
def test_fuzzed_bytes_never_break_the_server(server, data):
    channel = grpc.insecure_channel(server.address)
    raw = channel.unary_unary("/protores.v1.PoseService/Solve")
    try:
        raw(data, timeout=20)
    except grpc.RpcError as error:
        assert error.code() == grpc.StatusCode.INVALID_ARGUMENT, (error.code(), error.details())
    finally:
        channel.close()
    assert server.alive()


def test_health_service_reports_serving(server):
    health_pb2 = pytest.importorskip("grpc_health.v1.health_pb2")
    health_pb2_grpc = pytest.importorskip("grpc_health.v1.health_pb2_grpc")
    with grpc.insecure_channel(server.address) as channel:
        health = health_pb2_grpc.HealthStub(channel)
        for service in ("", "protores.v1.PoseService"):
            reply = health.Check(health_pb2.HealthCheckRequest(service=service), timeout=10)
            assert reply.status == health_pb2.HealthCheckResponse.SERVING


def test_reflection_lists_and_describes_the_service(server):
    pytest.importorskip("grpc_reflection.v1alpha.proto_reflection_descriptor_database")
    from google.protobuf.descriptor_pool import DescriptorPool
    from grpc_reflection.v1alpha.proto_reflection_descriptor_database import ProtoReflectionDescriptorDatabase

    with grpc.insecure_channel(server.address) as channel:
        database = ProtoReflectionDescriptorDatabase(channel)
        services = set(database.get_services())
        assert "protores.v1.PoseService" in services
        assert "grpc.health.v1.Health" in services
        pool = DescriptorPool(database)
        service = pool.FindServiceByName("protores.v1.PoseService")
        assert {m.name for m in service.methods} == {"GetInfo", "GetSkeleton", "Solve", "SolveStream"}


def test_missing_health_and_reflection_is_said_in_one_line(server):
    text = server.stderr_text()
    try:
        import grpc_health.v1.health  # noqa: F401
        import grpc_reflection.v1alpha.reflection  # noqa: F401
    except ImportError:
        lines = [line for line in text.splitlines() if "starting without" in line]
        assert len(lines) == 1, text
    else:
        assert "starting without" not in text


def test_refinement_option_is_carried_to_the_solver(client, solver):
    runtime, wire = _example(solver)
    strict = [wire[0], wire[2], wire[3]]  # a strict hand target, the head look-at, the hip rotation
    target = np.asarray(runtime[0].position)
    joint = runtime[0].joint
    default = client.solve(strict)  # 0 = the server's default, which is off
    off = client.solve(strict, refine_iterations=-1)
    refined = client.solve(strict, refine_iterations=8)
    assert client.info.default_refine_iterations == 0
    assert default.refine_iterations == 0 and off.refine_iterations == 0
    assert 1 <= refined.refine_iterations <= 8  # what the pose ran: up to 8, fewer once met
    np.testing.assert_allclose(default.global_positions, off.global_positions, atol=1e-6)
    before = np.linalg.norm(off.global_positions[joint] - target)
    after = np.linalg.norm(refined.global_positions[joint] - target)
    assert after < 0.01 and after < before / 5, (before, after)  # refinement ran (its accuracy: refine tests)


def test_concurrent_streams_share_forward_passes_and_each_keeps_its_accounting(server, solver):
    wires = [_example(solver, shift=0.003 * k)[1] for k in range(30)]
    def drag(k, c):
        with c.stream(return_global=False) as session:
            for wire in wires:
                session.send(wire)
        return list(session)

    results = _clients_at_once(server, 8, drag)
    for answers in results:
        assert answers[-1].sequence == 30
        assert len(answers) + sum(p.skipped for p in answers) == 30
    assert max(p.batch_size for answers in results for p in answers) > 1
