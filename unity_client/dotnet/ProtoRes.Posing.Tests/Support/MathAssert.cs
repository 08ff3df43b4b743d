using System;
using System.Numerics;
using Xunit;

namespace ProtoRes.Posing.Tests.Support
{
    /// <summary>Value assertions for vectors and rotations, with messages that show both sides.</summary>
    public static class MathAssert
    {
        /// <summary>|a - b| ≤ tolerance.</summary>
        public static void Near(Vector3 expected, Vector3 actual, double tolerance, string what = "")
        {
            var distance = Vector3.Distance(expected, actual);
            Assert.True(distance <= tolerance, $"{what}: expected {expected}, got {actual} (off by {distance:G4}, allowed {tolerance:G4})");
        }

        /// <summary>The rotations a and b differ by at most <paramref name="toleranceRadians"/> (q and -q are the same rotation).</summary>
        public static void Near(Quaternion expected, Quaternion actual, double toleranceRadians, string what = "")
        {
            var angle = AngleBetween(expected, actual);
            Assert.True(angle <= toleranceRadians,
                $"{what}: expected {expected}, got {actual} (off by {angle:G4} rad, allowed {toleranceRadians:G4})");
        }

        /// <summary>The angle of the rotation taking a to b, radians, in double precision.</summary>
        public static double AngleBetween(Quaternion a, Quaternion b)
        {
            var na = Math.Sqrt((double)a.X * a.X + (double)a.Y * a.Y + (double)a.Z * a.Z + (double)a.W * a.W);
            var nb = Math.Sqrt((double)b.X * b.X + (double)b.Y * b.Y + (double)b.Z * b.Z + (double)b.W * b.W);
            // |a - b| and |a + b| give a well-conditioned half angle where acos(dot) is not.
            var minus = Norm4(a.X / na - b.X / nb, a.Y / na - b.Y / nb, a.Z / na - b.Z / nb, a.W / na - b.W / nb);
            var plus = Norm4(a.X / na + b.X / nb, a.Y / na + b.Y / nb, a.Z / na + b.Z / nb, a.W / na + b.W / nb);
            return 4 * Math.Atan2(Math.Min(minus, plus), Math.Max(minus, plus));
        }

        /// <summary>The angle between two directions, degrees, via atan2(|a × b|, a · b) in double.</summary>
        public static double AngleDegrees(Vector3 a, Vector3 b)
        {
            double ax = a.X, ay = a.Y, az = a.Z, bx = b.X, by = b.Y, bz = b.Z;
            var cx = ay * bz - az * by;
            var cy = az * bx - ax * bz;
            var cz = ax * by - ay * bx;
            var cross = Math.Sqrt(cx * cx + cy * cy + cz * cz);
            var dot = ax * bx + ay * by + az * bz;
            return Math.Atan2(cross, dot) * 180.0 / Math.PI;
        }

        private static double Norm4(double x, double y, double z, double w) => Math.Sqrt(x * x + y * y + z * z + w * w);
    }
}
