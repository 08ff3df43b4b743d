#nullable enable
using System;
using System.Numerics;
using Protores.V1;
using Quaternion = System.Numerics.Quaternion;

namespace ProtoRes.Posing.Client
{
    /// <summary>
    /// Builds wire effectors in the SERVER frame (right-handed, Y up, metres; quaternions
    /// x, y, z, w). Convert from Unity with <c>ProtoRes.Posing.Kinematics.CoordinateFrames</c>
    /// first. Values are checked by the server, which names the bad field.
    /// </summary>
    public static class EffectorFactory
    {
        /// <summary>The joint's world position should be <paramref name="target"/> (metres).</summary>
        public static Effector Position(string joint, Vector3 target, float tolerance = 0f, float? weight = null)
        {
            var effector = Start(joint, EffectorType.Position, tolerance, weight);
            effector.TargetPosition = ToMessage(target);
            return effector;
        }

        /// <summary>The joint's world rotation should be <paramref name="rotation"/>.</summary>
        public static Effector Rotation(string joint, Quaternion rotation, float tolerance = 0f, float? weight = null)
        {
            var effector = Start(joint, EffectorType.Rotation, tolerance, weight);
            effector.Rotation = new Protores.V1.Quaternion { X = rotation.X, Y = rotation.Y, Z = rotation.Z, W = rotation.W };
            return effector;
        }

        /// <summary>The joint's local <paramref name="localDirection"/> should point at the world point <paramref name="target"/>.</summary>
        public static Effector LookAt(string joint, Vector3 target, Vector3 localDirection, float tolerance = 0f, float? weight = null)
        {
            var effector = Start(joint, EffectorType.LookAt, tolerance, weight);
            effector.TargetPosition = ToMessage(target);
            effector.LookAtDirection = ToMessage(localDirection);
            return effector;
        }

        private static Effector Start(string joint, EffectorType type, float tolerance, float? weight)
        {
            if (string.IsNullOrEmpty(joint))
                throw new ArgumentException("an effector needs a joint name", nameof(joint));
            var effector = new Effector { JointName = joint, Type = type, Tolerance = tolerance };
            if (weight.HasValue)
                effector.Weight = weight.Value;
            return effector;
        }

        private static Vec3 ToMessage(Vector3 v) => new Vec3 { X = v.X, Y = v.Y, Z = v.Z };
    }
}
