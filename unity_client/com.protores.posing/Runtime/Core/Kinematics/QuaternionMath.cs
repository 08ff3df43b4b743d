#nullable enable
using System;
using System.Numerics;

namespace ProtoRes.Posing.Kinematics
{
    /// <summary>Small rotation helpers shared by the core (quaternions act on column vectors).</summary>
    internal static class QuaternionMath
    {
        /// <summary>
        /// The shortest-arc rotation taking direction <paramref name="from"/> onto direction
        /// <paramref name="to"/> (neither need be unit; both must be non-zero). Opposite
        /// directions turn 180° about an axis perpendicular to <paramref name="from"/>.
        /// </summary>
        public static Quaternion FromTo(Vector3 from, Vector3 to)
        {
            var a = Vector3.Normalize(from);
            var b = Vector3.Normalize(to);
            var dot = Vector3.Dot(a, b);
            if (dot < -0.999999f)
            {
                // Any axis perpendicular to a will do; pick the one furthest from a's largest component.
                var axis = Vector3.Cross(Math.Abs(a.X) < 0.9f ? Vector3.UnitX : Vector3.UnitY, a);
                return Quaternion.CreateFromAxisAngle(Vector3.Normalize(axis), (float)Math.PI);
            }
            // q = (a × b, 1 + a·b) normalised is the half-angle rotation from a to b.
            var cross = Vector3.Cross(a, b);
            return Quaternion.Normalize(new Quaternion(cross.X, cross.Y, cross.Z, 1f + dot));
        }

        /// <summary>Throws unless every component is finite and the quaternion is non-zero; returns it normalised.</summary>
        public static Quaternion NormalizedOrThrow(Quaternion q, string what)
        {
            var lengthSquared = q.LengthSquared();
            if (!(lengthSquared > 0f) || float.IsInfinity(lengthSquared) || float.IsNaN(lengthSquared))
                throw new ArgumentException($"{what} is zero or not finite: {q}");
            return Quaternion.Normalize(q);
        }

        /// <summary>Whether every component is finite.</summary>
        public static bool IsFinite(Vector3 v) => IsFinite(v.X) && IsFinite(v.Y) && IsFinite(v.Z);

        /// <summary>Whether a float is neither NaN nor infinite (netstandard2.1 has float.IsFinite, but be explicit).</summary>
        public static bool IsFinite(float f) => !float.IsNaN(f) && !float.IsInfinity(f);
    }
}
