from google.protobuf.internal import containers as _containers
from google.protobuf.internal import enum_type_wrapper as _enum_type_wrapper
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from typing import ClassVar as _ClassVar, Iterable as _Iterable, Mapping as _Mapping, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor
EFFECTOR_TYPE_LOOK_AT: EffectorType
EFFECTOR_TYPE_POSITION: EffectorType
EFFECTOR_TYPE_ROTATION: EffectorType
EFFECTOR_TYPE_UNSPECIFIED: EffectorType

class CurrentPose(_message.Message):
    __slots__ = ["local_rotations", "root_position"]
    LOCAL_ROTATIONS_FIELD_NUMBER: _ClassVar[int]
    ROOT_POSITION_FIELD_NUMBER: _ClassVar[int]
    local_rotations: _containers.RepeatedScalarFieldContainer[float]
    root_position: _containers.RepeatedScalarFieldContainer[float]
    def __init__(self, root_position: _Optional[_Iterable[float]] = ..., local_rotations: _Optional[_Iterable[float]] = ...) -> None: ...

class Effector(_message.Message):
    __slots__ = ["joint_index", "joint_name", "look_at_direction", "rotation", "target_position", "tolerance", "type", "weight"]
    JOINT_INDEX_FIELD_NUMBER: _ClassVar[int]
    JOINT_NAME_FIELD_NUMBER: _ClassVar[int]
    LOOK_AT_DIRECTION_FIELD_NUMBER: _ClassVar[int]
    ROTATION_FIELD_NUMBER: _ClassVar[int]
    TARGET_POSITION_FIELD_NUMBER: _ClassVar[int]
    TOLERANCE_FIELD_NUMBER: _ClassVar[int]
    TYPE_FIELD_NUMBER: _ClassVar[int]
    WEIGHT_FIELD_NUMBER: _ClassVar[int]
    joint_index: int
    joint_name: str
    look_at_direction: Vec3
    rotation: Quaternion
    target_position: Vec3
    tolerance: float
    type: EffectorType
    weight: float
    def __init__(self, joint_index: _Optional[int] = ..., joint_name: _Optional[str] = ..., type: _Optional[_Union[EffectorType, str]] = ..., target_position: _Optional[_Union[Vec3, _Mapping]] = ..., rotation: _Optional[_Union[Quaternion, _Mapping]] = ..., look_at_direction: _Optional[_Union[Vec3, _Mapping]] = ..., tolerance: _Optional[float] = ..., weight: _Optional[float] = ...) -> None: ...

class GetInfoRequest(_message.Message):
    __slots__ = []
    def __init__(self) -> None: ...

class GetSkeletonRequest(_message.Message):
    __slots__ = []
    def __init__(self) -> None: ...

class Quaternion(_message.Message):
    __slots__ = ["w", "x", "y", "z"]
    W_FIELD_NUMBER: _ClassVar[int]
    X_FIELD_NUMBER: _ClassVar[int]
    Y_FIELD_NUMBER: _ClassVar[int]
    Z_FIELD_NUMBER: _ClassVar[int]
    w: float
    x: float
    y: float
    z: float
    def __init__(self, x: _Optional[float] = ..., y: _Optional[float] = ..., z: _Optional[float] = ..., w: _Optional[float] = ...) -> None: ...

class ServerInfo(_message.Message):
    __slots__ = ["architecture", "default_refine_iterations", "device", "joint_names", "max_batch", "max_concurrent_calls", "max_effectors", "max_request_bytes", "max_streams", "model_id", "num_joints", "protocol_major", "protocol_version", "server_version", "stream_idle_timeout_seconds"]
    ARCHITECTURE_FIELD_NUMBER: _ClassVar[int]
    DEFAULT_REFINE_ITERATIONS_FIELD_NUMBER: _ClassVar[int]
    DEVICE_FIELD_NUMBER: _ClassVar[int]
    JOINT_NAMES_FIELD_NUMBER: _ClassVar[int]
    MAX_BATCH_FIELD_NUMBER: _ClassVar[int]
    MAX_CONCURRENT_CALLS_FIELD_NUMBER: _ClassVar[int]
    MAX_EFFECTORS_FIELD_NUMBER: _ClassVar[int]
    MAX_REQUEST_BYTES_FIELD_NUMBER: _ClassVar[int]
    MAX_STREAMS_FIELD_NUMBER: _ClassVar[int]
    MODEL_ID_FIELD_NUMBER: _ClassVar[int]
    NUM_JOINTS_FIELD_NUMBER: _ClassVar[int]
    PROTOCOL_MAJOR_FIELD_NUMBER: _ClassVar[int]
    PROTOCOL_VERSION_FIELD_NUMBER: _ClassVar[int]
    SERVER_VERSION_FIELD_NUMBER: _ClassVar[int]
    STREAM_IDLE_TIMEOUT_SECONDS_FIELD_NUMBER: _ClassVar[int]
    architecture: str
    default_refine_iterations: int
    device: str
    joint_names: _containers.RepeatedScalarFieldContainer[str]
    max_batch: int
    max_concurrent_calls: int
    max_effectors: int
    max_request_bytes: int
    max_streams: int
    model_id: str
    num_joints: int
    protocol_major: int
    protocol_version: str
    server_version: str
    stream_idle_timeout_seconds: float
    def __init__(self, protocol_version: _Optional[str] = ..., protocol_major: _Optional[int] = ..., server_version: _Optional[str] = ..., model_id: _Optional[str] = ..., architecture: _Optional[str] = ..., num_joints: _Optional[int] = ..., joint_names: _Optional[_Iterable[str]] = ..., max_effectors: _Optional[int] = ..., default_refine_iterations: _Optional[int] = ..., max_batch: _Optional[int] = ..., max_request_bytes: _Optional[int] = ..., device: _Optional[str] = ..., max_streams: _Optional[int] = ..., stream_idle_timeout_seconds: _Optional[float] = ..., max_concurrent_calls: _Optional[int] = ...) -> None: ...

class Skeleton(_message.Message):
    __slots__ = ["joint_names", "mirror_pairs", "parents", "rest_offsets"]
    JOINT_NAMES_FIELD_NUMBER: _ClassVar[int]
    MIRROR_PAIRS_FIELD_NUMBER: _ClassVar[int]
    PARENTS_FIELD_NUMBER: _ClassVar[int]
    REST_OFFSETS_FIELD_NUMBER: _ClassVar[int]
    joint_names: _containers.RepeatedScalarFieldContainer[str]
    mirror_pairs: _containers.RepeatedScalarFieldContainer[int]
    parents: _containers.RepeatedScalarFieldContainer[int]
    rest_offsets: _containers.RepeatedScalarFieldContainer[float]
    def __init__(self, joint_names: _Optional[_Iterable[str]] = ..., parents: _Optional[_Iterable[int]] = ..., rest_offsets: _Optional[_Iterable[float]] = ..., mirror_pairs: _Optional[_Iterable[int]] = ...) -> None: ...

class SolveOptions(_message.Message):
    __slots__ = ["free_feet", "refine_iterations", "return_global"]
    FREE_FEET_FIELD_NUMBER: _ClassVar[int]
    REFINE_ITERATIONS_FIELD_NUMBER: _ClassVar[int]
    RETURN_GLOBAL_FIELD_NUMBER: _ClassVar[int]
    free_feet: bool
    refine_iterations: int
    return_global: bool
    def __init__(self, return_global: bool = ..., refine_iterations: _Optional[int] = ..., free_feet: bool = ...) -> None: ...

class SolveRequest(_message.Message):
    __slots__ = ["current_pose", "effectors", "options", "sequence"]
    CURRENT_POSE_FIELD_NUMBER: _ClassVar[int]
    EFFECTORS_FIELD_NUMBER: _ClassVar[int]
    OPTIONS_FIELD_NUMBER: _ClassVar[int]
    SEQUENCE_FIELD_NUMBER: _ClassVar[int]
    current_pose: CurrentPose
    effectors: _containers.RepeatedCompositeFieldContainer[Effector]
    options: SolveOptions
    sequence: int
    def __init__(self, sequence: _Optional[int] = ..., effectors: _Optional[_Iterable[_Union[Effector, _Mapping]]] = ..., options: _Optional[_Union[SolveOptions, _Mapping]] = ..., current_pose: _Optional[_Union[CurrentPose, _Mapping]] = ...) -> None: ...

class SolveResponse(_message.Message):
    __slots__ = ["batch_size", "global_positions", "global_rotations", "local_rotations", "model_id", "refine_iterations", "root_position", "sequence", "skipped", "solve_seconds", "unmet_effectors"]
    BATCH_SIZE_FIELD_NUMBER: _ClassVar[int]
    GLOBAL_POSITIONS_FIELD_NUMBER: _ClassVar[int]
    GLOBAL_ROTATIONS_FIELD_NUMBER: _ClassVar[int]
    LOCAL_ROTATIONS_FIELD_NUMBER: _ClassVar[int]
    MODEL_ID_FIELD_NUMBER: _ClassVar[int]
    REFINE_ITERATIONS_FIELD_NUMBER: _ClassVar[int]
    ROOT_POSITION_FIELD_NUMBER: _ClassVar[int]
    SEQUENCE_FIELD_NUMBER: _ClassVar[int]
    SKIPPED_FIELD_NUMBER: _ClassVar[int]
    SOLVE_SECONDS_FIELD_NUMBER: _ClassVar[int]
    UNMET_EFFECTORS_FIELD_NUMBER: _ClassVar[int]
    batch_size: int
    global_positions: _containers.RepeatedScalarFieldContainer[float]
    global_rotations: _containers.RepeatedScalarFieldContainer[float]
    local_rotations: _containers.RepeatedScalarFieldContainer[float]
    model_id: str
    refine_iterations: int
    root_position: _containers.RepeatedScalarFieldContainer[float]
    sequence: int
    skipped: int
    solve_seconds: float
    unmet_effectors: _containers.RepeatedScalarFieldContainer[int]
    def __init__(self, sequence: _Optional[int] = ..., skipped: _Optional[int] = ..., root_position: _Optional[_Iterable[float]] = ..., local_rotations: _Optional[_Iterable[float]] = ..., global_positions: _Optional[_Iterable[float]] = ..., global_rotations: _Optional[_Iterable[float]] = ..., model_id: _Optional[str] = ..., solve_seconds: _Optional[float] = ..., batch_size: _Optional[int] = ..., refine_iterations: _Optional[int] = ..., unmet_effectors: _Optional[_Iterable[int]] = ...) -> None: ...

class Vec3(_message.Message):
    __slots__ = ["x", "y", "z"]
    X_FIELD_NUMBER: _ClassVar[int]
    Y_FIELD_NUMBER: _ClassVar[int]
    Z_FIELD_NUMBER: _ClassVar[int]
    x: float
    y: float
    z: float
    def __init__(self, x: _Optional[float] = ..., y: _Optional[float] = ..., z: _Optional[float] = ...) -> None: ...

class EffectorType(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = []
