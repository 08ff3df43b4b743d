using System;
using System.Collections.Generic;
using System.Numerics;
using ProtoRes.Posing.RestPose;
using Xunit;

namespace ProtoRes.Posing.Tests.RestPose
{
    /// <summary>The rest-pose math the Unity rig builder uses, checked against matrices and by hand.</summary>
    public class RestPoseComposerTests
    {
        private static Quaternion RandomRotation(Random random)
        {
            var q = new Quaternion((float)(random.NextDouble() * 2 - 1), (float)(random.NextDouble() * 2 - 1),
                (float)(random.NextDouble() * 2 - 1), (float)(random.NextDouble() * 2 - 1));
            return Quaternion.Normalize(q);
        }

        private static Vector3 RandomVector(Random random, float size) =>
            new Vector3((float)(random.NextDouble() * 2 - 1), (float)(random.NextDouble() * 2 - 1), (float)(random.NextDouble() * 2 - 1)) * size;

        private static void Near(Vector3 expected, Vector3 actual, float tolerance)
        {
            Assert.True(Vector3.Distance(expected, actual) <= tolerance, $"expected {expected}, got {actual}");
        }

        private static void SameRotation(Quaternion expected, Quaternion actual, float tolerance)
        {
            var dot = Math.Abs(Quaternion.Dot(Quaternion.Normalize(expected), Quaternion.Normalize(actual)));
            Assert.True(1f - dot <= tolerance, $"expected {expected}, got {actual} (|dot| {dot})");
        }

        [Fact]
        public void AnEmptyChainIsTheCharacterRoot()
        {
            var root = RestPoseComposer.Compose(Array.Empty<NodeTransform>());
            Assert.Equal(Vector3.Zero, root.Position);
            Assert.Equal(Quaternion.Identity, root.Rotation);
            Assert.Equal(Vector3.One, root.Scale);
        }

        [Fact]
        public void AParentsRotationAndScaleCarryTheChildsOffset()
        {
            // Parent at (1,0,0), turned 90° about Y (taking +Z to +X), scaled 2: the child's (0,0,1) lands at (3,0,0).
            var turn = Quaternion.CreateFromAxisAngle(Vector3.UnitY, MathF.PI / 2f);
            var parent = new NodeTransform(new Vector3(1f, 0f, 0f), turn, new Vector3(2f, 2f, 2f));
            var child = new NodeTransform(new Vector3(0f, 0f, 1f), Quaternion.Identity, Vector3.One);
            var composed = RestPoseComposer.Compose(new[] { parent, child });
            Near(new Vector3(3f, 0f, 0f), composed.Position, 1e-6f);
            SameRotation(turn, composed.Rotation, 1e-7f);
            Assert.Equal(new Vector3(2f, 2f, 2f), composed.Scale);
        }

        [Fact]
        public void RandomChainsMatchMatrixComposition()
        {
            var random = new Random(12);
            for (var trial = 0; trial < 200; trial++)
            {
                var chain = new List<NodeTransform>();
                var matrix = Matrix4x4.Identity;
                var length = random.Next(1, 8);
                for (var k = 0; k < length; k++)
                {
                    // Uniform scale per node (Unity's own composition is exact only then).
                    var s = 0.5f + (float)random.NextDouble();
                    var node = new NodeTransform(RandomVector(random, 0.5f), RandomRotation(random), new Vector3(s, s, s));
                    chain.Add(node);
                    // Row vectors: local = S·R·T, world = local · parentWorld.
                    var local = Matrix4x4.CreateScale(node.Scale) * Matrix4x4.CreateFromQuaternion(node.Rotation)
                                * Matrix4x4.CreateTranslation(node.Position);
                    matrix = local * matrix;
                }
                var composed = RestPoseComposer.Compose(chain);
                Near(matrix.Translation, composed.Position, 1e-4f);
                Assert.True(Matrix4x4.Decompose(matrix, out var scale, out var rotation, out _));
                SameRotation(rotation, composed.Rotation, 1e-5f);
                Near(scale, composed.Scale, 1e-4f);
            }
        }

        [Fact]
        public void RelativeRebuildsTheChildFromItsParent()
        {
            var random = new Random(34);
            for (var trial = 0; trial < 200; trial++)
            {
                var parent = new NodeTransform(RandomVector(random, 1f), RandomRotation(random), Vector3.One);
                var child = new NodeTransform(RandomVector(random, 1f), RandomRotation(random), Vector3.One);
                var (position, rotation) = RestPoseComposer.Relative(parent, child);
                Near(child.Position, parent.Position + Vector3.Transform(position, parent.Rotation), 1e-5f);
                SameRotation(child.Rotation, parent.Rotation * rotation, 1e-6f);
            }
        }

        [Fact]
        public void NodesBetweenHumanoidBonesFoldIntoTheChildsRest()
        {
            // Hips → "Armature.001" (not humanoid) → Spine: Spine's rest relative to Hips is X·S.
            var random = new Random(56);
            var hips = new NodeTransform(new Vector3(0f, 1f, 0f), RandomRotation(random), Vector3.One);
            var between = new NodeTransform(RandomVector(random, 0.1f), RandomRotation(random), Vector3.One);
            var spine = new NodeTransform(RandomVector(random, 0.2f), RandomRotation(random), Vector3.One);
            var hipsRest = RestPoseComposer.Compose(new[] { hips });
            var spineRest = RestPoseComposer.Compose(new[] { hips, between, spine });
            var (position, rotation) = RestPoseComposer.Relative(hipsRest, spineRest);
            Near(between.Position + Vector3.Transform(spine.Position, between.Rotation), position, 1e-5f);
            SameRotation(between.Rotation * spine.Rotation, rotation, 1e-6f);
        }
    }
}
