#nullable enable
using System;
using System.Numerics;
using Quaternion = System.Numerics.Quaternion;

namespace ProtoRes.Posing.Client
{
    /// <summary>
    /// Makes <see cref="PoseEffector"/>s in the SERVER frame (right-handed, Y up, metres;
    /// quaternions x, y, z, w). Convert from Unity with <c>ProtoRes.Posing.Kinematics.CoordinateFrames</c>
    /// first. Each number is checked here (<see cref="ArgumentException"/> naming the
    /// parameter, see <see cref="PoseEffector"/>); what only the served skeleton can tell
    /// (an unknown joint, a zero rotation) the server names.
    /// </summary>
    public static class EffectorFactory
    {
        /// <summary>The joint's world position should be <paramref name="target"/> (metres).</summary>
        /// <param name="joint">The served skeleton's joint name.</param>
        /// <param name="target">World point, metres; finite.</param>
        /// <param name="tolerance">Metres, ≥ 0; 0 = strict.</param>
        /// <param name="weight">≥ 0, relative to the request's others; null = 1.</param>
        public static PoseEffector Position(string joint, Vector3 target, float tolerance = 0f, float? weight = null) =>
            new PoseEffector(EffectorKind.Position, joint, null, target, default, Vector3.Zero, tolerance, weight);

        /// <summary>The joint's world rotation should be <paramref name="rotation"/>.</summary>
        /// <param name="joint">The served skeleton's joint name.</param>
        /// <param name="rotation">World rotation, x y z w; finite (normalised by the server, which rejects zero).</param>
        /// <param name="tolerance">Radians, ≥ 0; 0 = strict.</param>
        /// <param name="weight">≥ 0, relative to the request's others; null = 1.</param>
        public static PoseEffector Rotation(string joint, Quaternion rotation, float tolerance = 0f, float? weight = null) =>
            new PoseEffector(EffectorKind.Rotation, joint, null, Vector3.Zero, rotation, Vector3.Zero, tolerance, weight);

        /// <summary>The joint's local <paramref name="localDirection"/> should point at the world point <paramref name="target"/>.</summary>
        /// <param name="joint">The served skeleton's joint name.</param>
        /// <param name="target">World point to look at, metres; finite.</param>
        /// <param name="localDirection">Direction in the joint's local frame; finite (normalised by the server, which rejects zero).</param>
        /// <param name="tolerance">Metres at the target, ≥ 0; 0 = strict.</param>
        /// <param name="weight">≥ 0, relative to the request's others; null = 1.</param>
        public static PoseEffector LookAt(string joint, Vector3 target, Vector3 localDirection, float tolerance = 0f, float? weight = null) =>
            new PoseEffector(EffectorKind.LookAt, joint, null, target, default, localDirection, tolerance, weight);
    }
}
