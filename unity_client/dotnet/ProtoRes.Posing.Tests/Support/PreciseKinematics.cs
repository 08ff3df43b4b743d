using System;
using System.Collections.Generic;
using System.Numerics;
using ProtoRes.Posing.Kinematics;
using ProtoRes.Posing.Retargeting;

namespace ProtoRes.Posing.Tests.Support
{
    /// <summary>
    /// Reference forward kinematics in double precision (server skeleton and Unity rig), so
    /// that checks at 1e-4° measure the core's float results, not the test's own rounding.
    /// Positions are returned as (x, y, z) rows.
    /// </summary>
    public static class PreciseKinematics
    {
        /// <summary>Server FK: G_j = G_parent L_j, p_j = p_parent + G_parent offset_j.</summary>
        public static double[,] ServerPositions(ServerSkeleton skeleton, Vector3 root, IReadOnlyList<Quaternion> local)
        {
            var count = skeleton.JointCount;
            var rotations = new double[count][];
            var positions = new double[count, 3];
            for (var j = 0; j < count; j++)
            {
                var q = Normalize(local[j]);
                var parent = skeleton.Parents[j];
                if (parent < 0)
                {
                    rotations[j] = q;
                    positions[j, 0] = root.X; positions[j, 1] = root.Y; positions[j, 2] = root.Z;
                    continue;
                }
                rotations[j] = Multiply(rotations[parent], q);
                var offset = Rotate(rotations[parent], skeleton.RestOffsets[j]);
                for (var k = 0; k < 3; k++) positions[j, k] = positions[parent, k] + offset[k];
            }
            return positions;
        }

        /// <summary>Unity FK of a retargeted pose: rest local positions (the hips' from the pose), the pose's local rotations.</summary>
        public static double[,] RigPositions(HumanoidRig rig, RetargetedPose pose)
        {
            var count = rig.BoneCount;
            var rotations = new double[count][];
            var positions = new double[count, 3];
            for (var b = 0; b < count; b++)
            {
                var bone = rig.Bones[b];
                var localPosition = b == pose.HipsBoneIndex ? pose.HipsLocalPosition : bone.RestLocalPosition;
                var q = Normalize(pose.LocalRotations[b]);
                if (bone.ParentIndex < 0)
                {
                    rotations[b] = q;
                    positions[b, 0] = localPosition.X; positions[b, 1] = localPosition.Y; positions[b, 2] = localPosition.Z;
                    continue;
                }
                var parent = bone.ParentIndex;
                rotations[b] = Multiply(rotations[parent], q);
                var offset = Rotate(rotations[parent], localPosition);
                for (var k = 0; k < 3; k++) positions[b, k] = positions[parent, k] + offset[k];
            }
            return positions;
        }

        /// <summary>The angle in degrees between row a→b of <paramref name="first"/> and row c→d of <paramref name="second"/>, the first mirrored in X when asked.</summary>
        public static double AngleDegrees(double[,] first, int a, int b, bool mirrorFirst, double[,] second, int c, int d)
        {
            var u = new[] { first[b, 0] - first[a, 0], first[b, 1] - first[a, 1], first[b, 2] - first[a, 2] };
            if (mirrorFirst) u[0] = -u[0];
            var v = new[] { second[d, 0] - second[c, 0], second[d, 1] - second[c, 1], second[d, 2] - second[c, 2] };
            var cx = u[1] * v[2] - u[2] * v[1];
            var cy = u[2] * v[0] - u[0] * v[2];
            var cz = u[0] * v[1] - u[1] * v[0];
            var dot = u[0] * v[0] + u[1] * v[1] + u[2] * v[2];
            return Math.Atan2(Math.Sqrt(cx * cx + cy * cy + cz * cz), dot) * 180.0 / Math.PI;
        }

        private static double[] Normalize(Quaternion q)
        {
            var n = Math.Sqrt((double)q.X * q.X + (double)q.Y * q.Y + (double)q.Z * q.Z + (double)q.W * q.W);
            return new[] { q.X / n, q.Y / n, q.Z / n, q.W / n };
        }

        // Hamilton product (x, y, z, w).
        private static double[] Multiply(double[] a, double[] b) => new[]
        {
            a[3] * b[0] + a[0] * b[3] + a[1] * b[2] - a[2] * b[1],
            a[3] * b[1] - a[0] * b[2] + a[1] * b[3] + a[2] * b[0],
            a[3] * b[2] + a[0] * b[1] - a[1] * b[0] + a[2] * b[3],
            a[3] * b[3] - a[0] * b[0] - a[1] * b[1] - a[2] * b[2],
        };

        // v' = v + 2w (u × v) + 2 u × (u × v), u = (x, y, z).
        private static double[] Rotate(double[] q, Vector3 v)
        {
            double x = q[0], y = q[1], z = q[2], w = q[3];
            double vx = v.X, vy = v.Y, vz = v.Z;
            var tx = 2 * (y * vz - z * vy);
            var ty = 2 * (z * vx - x * vz);
            var tz = 2 * (x * vy - y * vx);
            return new[]
            {
                vx + w * tx + (y * tz - z * ty),
                vy + w * ty + (z * tx - x * tz),
                vz + w * tz + (x * ty - y * tx),
            };
        }
    }
}
