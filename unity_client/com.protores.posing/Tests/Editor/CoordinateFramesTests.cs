// Edit-mode tests for the Unity Test Framework (Window > General > Test Runner). Unity is
// not on this project's machines, so they have NEVER RUN under Unity (and nothing in CI runs
// them); they are compiled on every build by the Unity-shaped compile check
// (unity_client/dotnet/ProtoRes.Posing.UnityCompileCheck/ProtoRes.Posing.Editor.Tests, against
// NUnit 3.6.0 and the core as Unity compiles it), which proves they compile, not that they pass.
// The same properties are tested on every build by the xunit suite in
// unity_client/dotnet/ProtoRes.Posing.Tests; these exist so a person with Unity can check that
// the core as Unity compiles it (its asmdef, its compiler, Mono) behaves the same.
using System;
using System.Numerics;
using NUnit.Framework;
using ProtoRes.Posing.Kinematics;

namespace ProtoRes.Posing.Tests
{
    public sealed class CoordinateFramesTests
    {
        private const float Tolerance = 1e-6f;

        [Test]
        public void MirrorXOfAPointFlipsOnlyX()
        {
            Vector3 mirrored = CoordinateFrames.MirrorX(new Vector3(0.25f, 1.5f, -0.75f));

            Assert.AreEqual(-0.25f, mirrored.X, Tolerance);
            Assert.AreEqual(1.5f, mirrored.Y, Tolerance);
            Assert.AreEqual(-0.75f, mirrored.Z, Tolerance);
        }

        [Test]
        public void MirrorXIsItsOwnInverseAndPreservesProducts()
        {
            var random = new Random(12);
            for (int trial = 0; trial < 200; trial++)
            {
                Quaternion a = RandomRotation(random);
                Quaternion b = RandomRotation(random);
                Vector3 v = new Vector3(Next(random), Next(random), Next(random));

                AssertClose(a, CoordinateFrames.MirrorX(CoordinateFrames.MirrorX(a)));
                AssertClose(v, CoordinateFrames.MirrorX(CoordinateFrames.MirrorX(v)));
                // C(ab) = C(a) C(b): local rotations convert with the same formula as world ones.
                AssertClose(CoordinateFrames.MirrorX(a * b), CoordinateFrames.MirrorX(a) * CoordinateFrames.MirrorX(b));
                // Rotating a mirrored vector by the mirrored rotation mirrors the rotated vector.
                AssertClose(CoordinateFrames.MirrorX(Vector3.Transform(v, a)),
                    Vector3.Transform(CoordinateFrames.MirrorX(v), CoordinateFrames.MirrorX(a)));
            }
        }

        private static float Next(Random random) => (float)(random.NextDouble() * 2.0 - 1.0);

        private static Quaternion RandomRotation(Random random)
        {
            var q = new Quaternion(Next(random), Next(random), Next(random), Next(random));
            return q.LengthSquared() < 1e-4f ? Quaternion.Identity : Quaternion.Normalize(q);
        }

        private static void AssertClose(Vector3 expected, Vector3 actual)
        {
            Assert.AreEqual(0f, Vector3.Distance(expected, actual), 1e-5f, $"{expected} vs {actual}");
        }

        private static void AssertClose(Quaternion expected, Quaternion actual)
        {
            // q and -q are the same rotation.
            float dot = Math.Abs(Quaternion.Dot(expected, actual));
            Assert.AreEqual(1f, dot, 1e-5f, $"{expected} vs {actual}");
        }
    }
}
