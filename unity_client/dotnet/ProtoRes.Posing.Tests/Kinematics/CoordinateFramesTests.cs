using System;
using System.Numerics;
using ProtoRes.Posing.Kinematics;
using ProtoRes.Posing.Tests.Support;
using Xunit;

namespace ProtoRes.Posing.Tests.Kinematics
{
    /// <summary>The X mirror's algebra, on random inputs (seeded).</summary>
    public class CoordinateFramesTests
    {
        private const int Samples = 500;

        [Fact]
        public void MirrorNegatesXOnlyAndFlipsTheQuaternionsYAndZ()
        {
            Assert.Equal(new Vector3(-1f, 2f, 3f), CoordinateFrames.ToUnity(new Vector3(1f, 2f, 3f)));
            Assert.Equal(new Vector3(-1f, 2f, 3f), CoordinateFrames.ToServer(new Vector3(1f, 2f, 3f)));
            Assert.Equal(new Quaternion(0.1f, -0.2f, -0.3f, 0.9f), CoordinateFrames.ToUnity(new Quaternion(0.1f, 0.2f, 0.3f, 0.9f)));
            Assert.Equal(new Quaternion(0.1f, -0.2f, -0.3f, 0.9f), CoordinateFrames.ToServer(new Quaternion(0.1f, 0.2f, 0.3f, 0.9f)));
        }

        [Fact]
        public void TheServersLeftSideBecomesTheCharactersLeftSide()
        {
            // Server: the CMU rig's left side is at +X; Unity: a character's right side is at +X.
            var skeleton = CmuSkeleton.Create();
            var leftShoulder = skeleton.RestOffsets[skeleton.IndexOf("lShldr")];
            Assert.True(leftShoulder.X > 0f);
            Assert.True(CoordinateFrames.ToUnity(leftShoulder).X < 0f);
            // Facing +Z is kept: a yaw of +30° in the server is a yaw of -30° in Unity (the mirror flips handedness).
            var yaw = Quaternion.CreateFromAxisAngle(Vector3.UnitY, 0.5f);
            MathAssert.Near(Quaternion.CreateFromAxisAngle(Vector3.UnitY, -0.5f), CoordinateFrames.ToUnity(yaw), 1e-6);
        }

        [Fact]
        public void PointsAndDirectionsAreAnInvolution()
        {
            var random = new Random(12);
            for (var i = 0; i < Samples; i++)
            {
                var v = RandomVector(random);
                Assert.Equal(v, CoordinateFrames.ToServer(CoordinateFrames.ToUnity(v)));
                Assert.Equal(v, CoordinateFrames.MirrorX(CoordinateFrames.MirrorX(v)));
                Assert.NotEqual(v, CoordinateFrames.MirrorX(v)); // not the identity (x is never 0 here)
            }
        }

        [Fact]
        public void QuaternionsAreAnInvolution()
        {
            var random = new Random(13);
            for (var i = 0; i < Samples; i++)
            {
                var q = SyntheticRigs.RandomRotation(random);
                Assert.Equal(q, CoordinateFrames.ToServer(CoordinateFrames.ToUnity(q)));
                Assert.Equal(q, CoordinateFrames.MirrorX(CoordinateFrames.MirrorX(q)));
            }
        }

        [Fact]
        public void ConversionRespectsProducts()
        {
            var random = new Random(14);
            for (var i = 0; i < Samples; i++)
            {
                var a = SyntheticRigs.RandomRotation(random);
                var b = SyntheticRigs.RandomRotation(random);
                var ofProduct = CoordinateFrames.ToUnity(a * b);
                var productOfConverted = CoordinateFrames.ToUnity(a) * CoordinateFrames.ToUnity(b);
                Assert.True((ofProduct - productOfConverted).Length() < 1e-6f, $"C(ab) {ofProduct} vs C(a)C(b) {productOfConverted}");
                // Inverses too (a local rotation L = P⁻¹ W converts term by term).
                MathAssert.Near(Quaternion.Inverse(CoordinateFrames.ToUnity(a)), CoordinateFrames.ToUnity(Quaternion.Inverse(a)), 1e-6);
            }
        }

        [Fact]
        public void RotatingThenConvertingEqualsConvertingThenRotating()
        {
            var random = new Random(15);
            for (var i = 0; i < Samples; i++)
            {
                var q = SyntheticRigs.RandomRotation(random);
                var v = RandomVector(random);
                var rotatedThenConverted = CoordinateFrames.ToUnity(Vector3.Transform(v, q));
                var convertedThenRotated = Vector3.Transform(CoordinateFrames.ToUnity(v), CoordinateFrames.ToUnity(q));
                MathAssert.Near(rotatedThenConverted, convertedThenRotated, 1e-5 * (1 + v.Length()), "C(q v) vs C(q) C(v)");
            }
        }

        [Fact]
        public void QuaternionConversionIsConjugationOfTheMatrixByTheMirror()
        {
            var random = new Random(16);
            var mirror = new double[,] { { -1, 0, 0 }, { 0, 1, 0 }, { 0, 0, 1 } };
            for (var i = 0; i < Samples; i++)
            {
                var q = SyntheticRigs.RandomRotation(random);
                var conjugated = Multiply(Multiply(mirror, ColumnMatrix(q)), mirror);
                var ofConverted = ColumnMatrix(CoordinateFrames.ToUnity(q));
                for (var r = 0; r < 3; r++)
                    for (var c = 0; c < 3; c++)
                        Assert.True(Math.Abs(conjugated[r, c] - ofConverted[r, c]) < 1e-6,
                            $"M R M [{r},{c}] = {conjugated[r, c]} but R(C(q)) [{r},{c}] = {ofConverted[r, c]} for q = {q}");
                // The mirror is a reflection and the conjugate still a proper rotation.
                Assert.Equal(1.0, Determinant(ofConverted), 5);
            }
        }

        [Fact]
        public void ArrayHelpersConvertEveryElementAndWorkInPlace()
        {
            var random = new Random(17);
            var points = new Vector3[7];
            var rotations = new Quaternion[7];
            for (var i = 0; i < points.Length; i++)
            {
                points[i] = RandomVector(random);
                rotations[i] = SyntheticRigs.RandomRotation(random);
            }
            var pointsOut = new Vector3[7];
            var rotationsOut = new Quaternion[7];
            CoordinateFrames.MirrorX(points, pointsOut);
            CoordinateFrames.MirrorX(rotations, rotationsOut);
            for (var i = 0; i < points.Length; i++)
            {
                Assert.Equal(CoordinateFrames.MirrorX(points[i]), pointsOut[i]);
                Assert.Equal(CoordinateFrames.MirrorX(rotations[i]), rotationsOut[i]);
            }
            CoordinateFrames.MirrorX(pointsOut, pointsOut);
            CoordinateFrames.MirrorX(rotationsOut, rotationsOut);
            Assert.Equal(points, pointsOut);
            Assert.Equal(rotations, rotationsOut);
            Assert.Throws<ArgumentException>(() => CoordinateFrames.MirrorX(points, new Vector3[6]));
        }

        private static Vector3 RandomVector(Random random) =>
            new Vector3(0.1f + 3f * (float)random.NextDouble(), SyntheticRigs.Gaussian(random), SyntheticRigs.Gaussian(random))
            * (random.Next(2) == 0 ? 1f : -1f);

        /// <summary>The column-vector matrix of q: column i is q applied to the i-th axis.</summary>
        private static double[,] ColumnMatrix(Quaternion q)
        {
            var m = new double[3, 3];
            var axes = new[] { Vector3.UnitX, Vector3.UnitY, Vector3.UnitZ };
            for (var c = 0; c < 3; c++)
            {
                var column = Vector3.Transform(axes[c], q);
                m[0, c] = column.X;
                m[1, c] = column.Y;
                m[2, c] = column.Z;
            }
            return m;
        }

        private static double[,] Multiply(double[,] a, double[,] b)
        {
            var m = new double[3, 3];
            for (var r = 0; r < 3; r++)
                for (var c = 0; c < 3; c++)
                    for (var k = 0; k < 3; k++)
                        m[r, c] += a[r, k] * b[k, c];
            return m;
        }

        private static double Determinant(double[,] m) =>
            m[0, 0] * (m[1, 1] * m[2, 2] - m[1, 2] * m[2, 1]) - m[0, 1] * (m[1, 0] * m[2, 2] - m[1, 2] * m[2, 0])
            + m[0, 2] * (m[1, 0] * m[2, 1] - m[1, 1] * m[2, 0]);
    }
}
