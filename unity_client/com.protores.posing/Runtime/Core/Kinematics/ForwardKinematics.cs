#nullable enable
using System;
using System.Collections.Generic;
using System.Numerics;

namespace ProtoRes.Posing.Kinematics
{
    /// <summary>
    /// Forward kinematics of a server pose, in the server's frame, as the server computes it:
    /// world rotation <c>G_j = G_parent(j) · L_j</c> and world position
    /// <c>p_j = p_parent(j) + G_parent(j) · offset_j</c>, with the root at the solved root
    /// position and <c>G_root = L_root</c>. Quaternions are (x, y, z, w) and act on column
    /// vectors (<c>v_world = q v_local q⁻¹</c>).
    /// </summary>
    public static class ForwardKinematics
    {
        /// <summary>
        /// World positions and rotations of every joint. Local rotations are normalised first
        /// (the server's quaternion-to-matrix conversion does the same), and each world rotation
        /// is re-normalised so float error does not grow along long chains.
        /// </summary>
        /// <param name="skeleton">Joint hierarchy and rest offsets (metres).</param>
        /// <param name="root">The root's world position (metres).</param>
        /// <param name="local">One local rotation per joint (the root's is its world rotation).</param>
        /// <param name="positionsOut">Receives one world position per joint.</param>
        /// <param name="rotationsOut">Receives one world rotation per joint.</param>
        public static void Compute(ServerSkeleton skeleton, Vector3 root, IReadOnlyList<Quaternion> local,
            Vector3[] positionsOut, Quaternion[] rotationsOut)
        {
            var count = skeleton.JointCount;
            if (local.Count != count)
                throw new ArgumentException($"the pose has {local.Count} local rotations but the skeleton has {count} joints", nameof(local));
            if (positionsOut.Length != count || rotationsOut.Length != count)
                throw new ArgumentException(
                    $"output arrays hold {positionsOut.Length} positions and {rotationsOut.Length} rotations; the skeleton has {count} joints");
            var parents = skeleton.Parents;
            var offsets = skeleton.RestOffsets;
            rotationsOut[0] = NormalizedLocal(local[0], 0);
            positionsOut[0] = root;
            for (var j = 1; j < count; j++)
            {
                var parent = parents[j];
                var parentRotation = rotationsOut[parent];
                positionsOut[j] = positionsOut[parent] + Vector3.Transform(offsets[j], parentRotation);
                rotationsOut[j] = Quaternion.Normalize(parentRotation * NormalizedLocal(local[j], j));
            }
        }

        /// <summary>
        /// The rest pose (every local rotation identity, the root at its rest offset): world
        /// rotations are all identity, so only positions are returned.
        /// </summary>
        /// <param name="skeleton">Joint hierarchy and rest offsets (metres).</param>
        /// <param name="positionsOut">Receives one rest world position per joint.</param>
        public static void RestPositions(ServerSkeleton skeleton, Vector3[] positionsOut)
        {
            var count = skeleton.JointCount;
            if (positionsOut.Length != count)
                throw new ArgumentException($"output array holds {positionsOut.Length} positions; the skeleton has {count} joints", nameof(positionsOut));
            positionsOut[0] = skeleton.RestOffsets[0];
            for (var j = 1; j < count; j++)
                positionsOut[j] = positionsOut[skeleton.Parents[j]] + skeleton.RestOffsets[j];
        }

        // Formats its message only on failure: FK runs per frame and must not allocate.
        private static Quaternion NormalizedLocal(Quaternion q, int joint)
        {
            var lengthSquared = q.LengthSquared();
            if (!(lengthSquared > 0f) || float.IsInfinity(lengthSquared))
                throw new ArgumentException($"local rotation of joint {joint} is zero or not finite: {q}");
            return Quaternion.Normalize(q);
        }
    }
}
