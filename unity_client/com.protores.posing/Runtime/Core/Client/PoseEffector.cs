#nullable enable
using System;
using System.Globalization;
using System.Numerics;
using Quaternion = System.Numerics.Quaternion;

namespace ProtoRes.Posing.Client
{
    /// <summary>
    /// One constraint of a solve, in the SERVER frame (right-handed, Y up, metres; quaternions
    /// x, y, z, w): convert from Unity with <c>ProtoRes.Posing.Kinematics.CoordinateFrames</c>
    /// first. Immutable; made by <see cref="EffectorFactory"/> and changed with the
    /// <c>With…</c> methods, which return a copy.
    /// </summary>
    /// <remarks>
    /// Every number is checked when the effector is made, as the server checks it (finite,
    /// |value| ≤ <see cref="MaxMagnitude"/>, tolerance and weight ≥ 0), so a bad value throws
    /// <see cref="ArgumentException"/> naming the parameter here instead of failing the
    /// request or the drag later. What only the served skeleton or the whole request can tell
    /// is left to the server, which names the bad field in a
    /// <see cref="PoseServiceException"/>: an unknown joint name or an index past the last
    /// joint, a zero rotation or look-at direction, every weight zero.
    /// </remarks>
    public sealed class PoseEffector
    {
        /// <summary>
        /// The largest |coordinate|, tolerance or weight the server accepts (its
        /// <c>MAX_COORDINATE</c>: far beyond any pose, small enough that float arithmetic
        /// in the network cannot overflow).
        /// </summary>
        public const float MaxMagnitude = 1.0e4f;

        internal PoseEffector(EffectorKind kind, string? joint, int? jointIndex, Vector3 target, Quaternion rotation,
            Vector3 localDirection, float tolerance, float? weight)
        {
            if (kind != EffectorKind.Position && kind != EffectorKind.Rotation && kind != EffectorKind.LookAt)
                throw new ArgumentException($"{kind} is not an effector kind", nameof(kind));
            if (jointIndex.HasValue)
            {
                if (jointIndex.Value < 0)
                    throw new ArgumentOutOfRangeException(nameof(jointIndex), jointIndex.Value, "a joint index is 0 or more");
                joint = null;
            }
            else if (string.IsNullOrEmpty(joint))
            {
                throw new ArgumentException("an effector needs a joint name", nameof(joint));
            }
            if (kind != EffectorKind.Rotation)
                RequireInRange(target.X, target.Y, target.Z, nameof(target));
            if (kind == EffectorKind.Rotation)
                RequireInRange(rotation.X, rotation.Y, rotation.Z, nameof(rotation), rotation.W);
            if (kind == EffectorKind.LookAt)
                RequireInRange(localDirection.X, localDirection.Y, localDirection.Z, nameof(localDirection));
            RequireNonNegative(tolerance, nameof(tolerance));
            if (weight.HasValue)
                RequireNonNegative(weight.Value, nameof(weight));
            Kind = kind;
            JointName = joint;
            JointIndex = jointIndex;
            // Only the fields of the kind are kept: two equal requests look equal.
            Target = kind == EffectorKind.Rotation ? Vector3.Zero : target;
            Rotation = kind == EffectorKind.Rotation ? rotation : default;
            LocalDirection = kind == EffectorKind.LookAt ? localDirection : Vector3.Zero;
            Tolerance = tolerance;
            Weight = weight;
        }

        /// <summary>What the effector asks of its joint.</summary>
        public EffectorKind Kind { get; }

        /// <summary>The joint, by the served skeleton's name; null when it is addressed by <see cref="JointIndex"/>.</summary>
        public string? JointName { get; }

        /// <summary>The joint, by its index in the served skeleton; null when it is addressed by <see cref="JointName"/>.</summary>
        public int? JointIndex { get; }

        /// <summary>
        /// <see cref="EffectorKind.Position"/>: the joint's world target (metres);
        /// <see cref="EffectorKind.LookAt"/>: the world point to look at; zero for a rotation.
        /// </summary>
        public Vector3 Target { get; }

        /// <summary>
        /// <see cref="EffectorKind.Rotation"/>: the joint's world rotation (normalised by the
        /// server); the zero quaternion otherwise.
        /// </summary>
        public Quaternion Rotation { get; }

        /// <summary>
        /// <see cref="EffectorKind.LookAt"/>: the direction in the joint's local frame that
        /// should point at <see cref="Target"/> (normalised by the server); zero otherwise.
        /// </summary>
        public Vector3 LocalDirection { get; }

        /// <summary>
        /// How strictly to honour the effector, ≥ 0 (0 = strict): metres for a position,
        /// radians for a rotation, metres at the target for a look-at.
        /// </summary>
        public float Tolerance { get; }

        /// <summary>Blend weight, ≥ 0 and relative to the request's others; null = the server's default, 1; 0 = ignored.</summary>
        public float? Weight { get; }

        /// <summary>A copy on the joint named <paramref name="joint"/>.</summary>
        public PoseEffector WithJoint(string joint) =>
            new PoseEffector(Kind, joint, null, Target, Rotation, LocalDirection, Tolerance, Weight);

        /// <summary>A copy on the joint with index <paramref name="jointIndex"/> in the served skeleton.</summary>
        public PoseEffector WithJointIndex(int jointIndex) =>
            new PoseEffector(Kind, null, jointIndex, Target, Rotation, LocalDirection, Tolerance, Weight);

        /// <summary>A copy with another <see cref="Target"/>; throws <see cref="InvalidOperationException"/> on a rotation effector.</summary>
        public PoseEffector WithTarget(Vector3 target)
        {
            if (Kind == EffectorKind.Rotation)
                throw new InvalidOperationException("a rotation effector has no target");
            return new PoseEffector(Kind, JointName, JointIndex, target, Rotation, LocalDirection, Tolerance, Weight);
        }

        /// <summary>A copy with another <see cref="Rotation"/>; throws <see cref="InvalidOperationException"/> unless this is a rotation effector.</summary>
        public PoseEffector WithRotation(Quaternion rotation)
        {
            if (Kind != EffectorKind.Rotation)
                throw new InvalidOperationException($"a {Kind} effector has no rotation");
            return new PoseEffector(Kind, JointName, JointIndex, Target, rotation, LocalDirection, Tolerance, Weight);
        }

        /// <summary>A copy with another <see cref="LocalDirection"/>; throws <see cref="InvalidOperationException"/> unless this is a look-at effector.</summary>
        public PoseEffector WithLocalDirection(Vector3 localDirection)
        {
            if (Kind != EffectorKind.LookAt)
                throw new InvalidOperationException($"a {Kind} effector has no look-at direction");
            return new PoseEffector(Kind, JointName, JointIndex, Target, Rotation, localDirection, Tolerance, Weight);
        }

        /// <summary>A copy with another <see cref="Tolerance"/>.</summary>
        public PoseEffector WithTolerance(float tolerance) =>
            new PoseEffector(Kind, JointName, JointIndex, Target, Rotation, LocalDirection, tolerance, Weight);

        /// <summary>A copy with another <see cref="Weight"/> (null = the server's default, 1).</summary>
        public PoseEffector WithWeight(float? weight) =>
            new PoseEffector(Kind, JointName, JointIndex, Target, Rotation, LocalDirection, Tolerance, weight);

        /// <summary>E.g. <c>Position lHand (0.25, 0.85, 0.05) tolerance 0.02</c>.</summary>
        public override string ToString()
        {
            var joint = JointName ?? "#" + JointIndex!.Value.ToString(CultureInfo.InvariantCulture);
            var what = Kind switch
            {
                EffectorKind.Rotation => Format(Rotation.X, Rotation.Y, Rotation.Z, Rotation.W),
                EffectorKind.LookAt => Format(Target.X, Target.Y, Target.Z) + " along " + Format(LocalDirection.X, LocalDirection.Y, LocalDirection.Z),
                _ => Format(Target.X, Target.Y, Target.Z),
            };
            var text = $"{Kind} {joint} {what} tolerance {Tolerance.ToString("g", CultureInfo.InvariantCulture)}";
            return Weight.HasValue ? text + " weight " + Weight.Value.ToString("g", CultureInfo.InvariantCulture) : text;
        }

        /// <summary>The wire message: the one place an effector becomes a <c>protores.v1.Effector</c>.</summary>
        internal Protores.V1.Effector ToMessage()
        {
            var message = new Protores.V1.Effector { Tolerance = Tolerance };
            if (JointIndex.HasValue)
                message.JointIndex = (uint)JointIndex.Value;
            else
                message.JointName = JointName;
            if (Weight.HasValue)
                message.Weight = Weight.Value;
            switch (Kind)
            {
                case EffectorKind.Position:
                    message.Type = Protores.V1.EffectorType.Position;
                    message.TargetPosition = ToMessage(Target);
                    break;
                case EffectorKind.Rotation:
                    message.Type = Protores.V1.EffectorType.Rotation;
                    message.Rotation = new Protores.V1.Quaternion { X = Rotation.X, Y = Rotation.Y, Z = Rotation.Z, W = Rotation.W };
                    break;
                default:
                    message.Type = Protores.V1.EffectorType.LookAt;
                    message.TargetPosition = ToMessage(Target);
                    message.LookAtDirection = ToMessage(LocalDirection);
                    break;
            }
            return message;
        }

        private static Protores.V1.Vec3 ToMessage(Vector3 v) => new Protores.V1.Vec3 { X = v.X, Y = v.Y, Z = v.Z };

        private static void RequireInRange(float x, float y, float z, string parameter, float w = 0f)
        {
            // One comparison per value covers NaN (always false), the infinities and the range.
            if (InRange(x) && InRange(y) && InRange(z) && InRange(w))
                return;
            var values = parameter == "rotation" ? Format(x, y, z, w) : Format(x, y, z);
            throw new ArgumentException(
                $"{parameter} {values}: every component must be a finite number with |value| <= {MaxMagnitude:g}", parameter);
        }

        private static void RequireNonNegative(float value, string parameter)
        {
            if (!(value >= 0f && value <= MaxMagnitude))
                throw new ArgumentException(
                    $"{parameter} {value.ToString("g", CultureInfo.InvariantCulture)}: must be a finite number in [0, {MaxMagnitude:g}]", parameter);
        }

        private static bool InRange(float value) => value >= -MaxMagnitude && value <= MaxMagnitude;

        private static string Format(params float[] values)
        {
            var parts = new string[values.Length];
            for (var i = 0; i < values.Length; i++)
                parts[i] = values[i].ToString("g", CultureInfo.InvariantCulture);
            return "(" + string.Join(", ", parts) + ")";
        }
    }
}
