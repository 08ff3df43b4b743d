// PLACEHOLDER UNTIL THE REAL CORE IS MERGED; DELETE THEN (and its line in the csproj).
// Minimal declarations of just the core contract types the Unity layer uses, written from the
// contract in the helpers' brief so the Unity layer compiles before the core exists. Every
// body throws. Shapes copied (as declarations only) from the public members the "client" and
// "kin" helpers had committed on h-client / h-kin when this was written; the lead fixes any
// drift when merging the real core.
#pragma warning disable CS0067 // events never raised: placeholders
using System;
using System.Collections.Generic;
using System.Net.Http;
using System.Numerics;
using System.Threading;
using System.Threading.Tasks;
using ProtoRes.Posing.Kinematics;
using Protores.V1;
using Quaternion = System.Numerics.Quaternion;

namespace ProtoRes.Posing.Client
{
    public sealed class PoseClientOptions
    {
        public Uri Address { get; set; } = new Uri("http://127.0.0.1:50051");
        public HttpMessageHandler? HttpHandler { get; set; }
        public string? Token { get; set; }
        public bool DisposeHttpHandler { get; set; }
        public TimeSpan CallDeadline { get; set; } = TimeSpan.FromSeconds(5);
    }

    public sealed class DragSessionOptions
    {
    }

    public enum ConnectionState
    {
        Connecting,
        Connected,
        Reconnecting,
        Closed,
        Failed,
    }

    public sealed class DragCounters
    {
        public ulong Sent => throw new NotImplementedException("placeholder");
        public ulong Answered => throw new NotImplementedException("placeholder");
        public ulong Skipped => throw new NotImplementedException("placeholder");
        public ulong Dropped => throw new NotImplementedException("placeholder");
    }

    public sealed class PoseClient : IDisposable
    {
        public static Task<PoseClient> ConnectAsync(PoseClientOptions options, CancellationToken ct = default) =>
            throw new NotImplementedException("placeholder");
        public ServerInfo Info => throw new NotImplementedException("placeholder");
        public ServerSkeleton Skeleton => throw new NotImplementedException("placeholder");
        public event Action<ServerInfo>? ModelChanged;
        public Task<SolvedPose> SolveAsync(IReadOnlyList<Effector> effectors, SolveOptions? options = null, CancellationToken ct = default) =>
            throw new NotImplementedException("placeholder");
        public DragSession StartDrag(DragSessionOptions? options = null) => throw new NotImplementedException("placeholder");
        public void Dispose() => throw new NotImplementedException("placeholder");
    }

    public sealed class DragSession : IDisposable
    {
        public ulong Send(IReadOnlyList<Effector> effectors, SolveOptions? options = null) => throw new NotImplementedException("placeholder");
        public SolvedPose? Latest => throw new NotImplementedException("placeholder");
        public event Action<SolvedPose>? Answered;
        public event Action<Exception>? Faulted;
        public DragCounters Counters => throw new NotImplementedException("placeholder");
        public ConnectionState State => throw new NotImplementedException("placeholder");
        public Task<SolvedPose> WaitForAnswerAsync(ulong sequence, TimeSpan timeout, CancellationToken ct = default) =>
            throw new NotImplementedException("placeholder");
        public Task CompleteAsync() => throw new NotImplementedException("placeholder");
        public void Dispose() => throw new NotImplementedException("placeholder");
    }

    public sealed class PoseServiceException : Exception
    {
        public Grpc.Core.StatusCode StatusCode => throw new NotImplementedException("placeholder");
        public string Detail => throw new NotImplementedException("placeholder");
    }
}

namespace ProtoRes.Posing.Kinematics
{
    public static class ToleranceCurve
    {
        public static float ToleranceFromSlider(float lambda) => throw new NotImplementedException("placeholder");
        public static float SliderFromTolerance(float tolerance) => throw new NotImplementedException("placeholder");
    }
}

namespace ProtoRes.Posing.Retargeting
{
    public enum PinKind
    {
        Position,
        Rotation,
        LookAt,
    }

    public sealed class PosingPin
    {
        public PosingPin(string bone, PinKind kind) => throw new NotImplementedException("placeholder");
        public string Bone { get; set; } = "";
        public PinKind Kind { get; set; }
        public Vector3 Target { get; set; }
        public Quaternion Rotation { get; set; } = Quaternion.Identity;
        public Vector3 LocalDirection { get; set; } = Vector3.UnitZ;
        public float Looseness { get; set; }
        public float Weight { get; set; } = 1f;
    }

    public sealed class HumanoidBone
    {
        public HumanoidBone(string name, int parentIndex, Vector3 restLocalPosition, Quaternion restLocalRotation) =>
            throw new NotImplementedException("placeholder");
        public string Name => throw new NotImplementedException("placeholder");
        public int ParentIndex => throw new NotImplementedException("placeholder");
    }

    public sealed class HumanoidRig
    {
        public HumanoidRig(IReadOnlyList<HumanoidBone> bones) => throw new NotImplementedException("placeholder");
        public IReadOnlyList<HumanoidBone> Bones => throw new NotImplementedException("placeholder");
        public int BoneCount => throw new NotImplementedException("placeholder");
        public int IndexOf(string boneName) => throw new NotImplementedException("placeholder");
    }

    public sealed class JointMap
    {
        public static JointMap CmuDefault => throw new NotImplementedException("placeholder");
        public IReadOnlyDictionary<string, string> Bones => throw new NotImplementedException("placeholder");
        public IReadOnlyDictionary<string, string> Points => throw new NotImplementedException("placeholder");
        public JointMap Map(string joint, string bone) => throw new NotImplementedException("placeholder");
        public bool Remove(string joint) => throw new NotImplementedException("placeholder");
    }

    public sealed class RetargetedPose
    {
        public Quaternion[] LocalRotations => throw new NotImplementedException("placeholder");
        public Quaternion[] WorldRotations => throw new NotImplementedException("placeholder");
        public int HipsBoneIndex => throw new NotImplementedException("placeholder");
        public Vector3 HipsLocalPosition => throw new NotImplementedException("placeholder");
        public ulong Sequence => throw new NotImplementedException("placeholder");
    }

    public sealed class Retargeter
    {
        public Retargeter(ServerSkeleton skeleton, HumanoidRig rig, JointMap map) => throw new NotImplementedException("placeholder");
        public RetargetedPose Apply(SolvedPose pose) => throw new NotImplementedException("placeholder");
        public Effector ToServer(PosingPin pin) => throw new NotImplementedException("placeholder");
        public HumanoidRig Rig => throw new NotImplementedException("placeholder");
        public int JointOfBone(int bone) => throw new NotImplementedException("placeholder");
    }
}
