using System;
using System.Collections.Generic;
using System.Numerics;
using ProtoRes.Posing.Client;
using ProtoRes.Posing.Kinematics;
using ProtoRes.Posing.Tests.Support;
using Xunit;
using Xunit.Abstractions;

namespace ProtoRes.Posing.Tests.Kinematics
{
    /// <summary>Pure FK facts (no server).</summary>
    public class ForwardKinematicsTests
    {
        [Fact]
        public void TheRestPoseIsTheSumOfOffsets()
        {
            var skeleton = CmuSkeleton.Create();
            var identity = new Quaternion[skeleton.JointCount];
            for (var j = 0; j < identity.Length; j++) identity[j] = Quaternion.Identity;
            var positions = new Vector3[skeleton.JointCount];
            var rotations = new Quaternion[skeleton.JointCount];
            ForwardKinematics.Compute(skeleton, skeleton.RestOffsets[0], identity, positions, rotations);
            var rest = new Vector3[skeleton.JointCount];
            ForwardKinematics.RestPositions(skeleton, rest);
            var lHand = skeleton.IndexOf("lHand");
            // lHand = chest chain + lShldr + lForeArm + lHand offsets.
            var expected = new Vector3(0f, 0.206881f + 0.117043f, -0.0073152f - 0.0048768f)
                           + new Vector3(0.1146048f, 0.1731267f, -0.0341376f) + new Vector3(0.281742f, -0.017115f, 0.0048768f)
                           + new Vector3(0.225879f, 0.00773209f, 0.0707136f);
            MathAssert.Near(expected, positions[lHand], 1e-6, "lHand at rest");
            for (var j = 0; j < skeleton.JointCount; j++)
            {
                MathAssert.Near(rest[j], positions[j], 1e-7, skeleton.JointNames[j]);
                Assert.Equal(Quaternion.Identity, rotations[j]);
            }
        }

        [Fact]
        public void ARotationOfAJointMovesOnlyItsDescendants()
        {
            var skeleton = CmuSkeleton.Create();
            var local = new Quaternion[skeleton.JointCount];
            for (var j = 0; j < local.Length; j++) local[j] = Quaternion.Identity;
            var lShldr = skeleton.IndexOf("lShldr");
            // 90° about -Z (server frame) swings the left arm (+X) down to -Y.
            local[lShldr] = Quaternion.CreateFromAxisAngle(-Vector3.UnitZ, (float)Math.PI / 2);
            var positions = new Vector3[skeleton.JointCount];
            var rotations = new Quaternion[skeleton.JointCount];
            var root = new Vector3(0.5f, 1f, -2f);
            ForwardKinematics.Compute(skeleton, root, local, positions, rotations);
            var rest = new Vector3[skeleton.JointCount];
            ForwardKinematics.RestPositions(skeleton, rest);
            var lForeArm = skeleton.IndexOf("lForeArm");
            var armOffset = skeleton.RestOffsets[lForeArm];
            MathAssert.Near(positions[lShldr] + new Vector3(armOffset.Y, -armOffset.X, armOffset.Z), positions[lForeArm], 1e-6, "lForeArm");
            MathAssert.Near(local[lShldr], rotations[skeleton.IndexOf("lHand")], 1e-6, "lHand inherits the shoulder's rotation");
            MathAssert.Near(rest[skeleton.IndexOf("rHand")] + root, positions[skeleton.IndexOf("rHand")], 1e-6, "rHand untouched");
        }

        [Fact]
        public void BadInputIsRejectedWithTheJoint()
        {
            var skeleton = CmuSkeleton.Create();
            var local = new Quaternion[skeleton.JointCount];
            for (var j = 0; j < local.Length; j++) local[j] = Quaternion.Identity;
            local[4] = new Quaternion(0f, 0f, 0f, 0f);
            var error = Assert.Throws<ArgumentException>(() =>
                ForwardKinematics.Compute(skeleton, Vector3.Zero, local, new Vector3[19], new Quaternion[19]));
            Assert.Contains("joint 4", error.Message);
            Assert.Throws<ArgumentException>(() =>
                ForwardKinematics.Compute(skeleton, Vector3.Zero, new Quaternion[3], new Vector3[19], new Quaternion[19]));
        }
    }

    /// <summary>C# FK of the server's answers equals the server's own global positions.</summary>
    public class ForwardKinematicsServerTests : IClassFixture<KinematicsServerFixture>
    {
        private readonly KinematicsServerFixture _server;
        private readonly ITestOutputHelper _output;

        public ForwardKinematicsServerTests(KinematicsServerFixture server, ITestOutputHelper output)
        {
            _server = server;
            _output = output;
        }

        [Fact]
        public void TheTestCopyOfTheSkeletonIsTheServers()
        {
            var copy = CmuSkeleton.Create();
            var served = _server.Skeleton;
            Assert.Equal(served.JointNames, copy.JointNames);
            Assert.Equal(served.Parents, copy.Parents);
            for (var j = 0; j < copy.JointCount; j++)
                MathAssert.Near(served.RestOffsets[j], copy.RestOffsets[j], 1e-7, copy.JointNames[j]);
        }

        [Fact]
        public void FkOfReturnedLocalRotationsEqualsTheServersGlobalPositions()
        {
            var random = new Random(21);
            var requests = new List<List<PoseEffector>> { EffectorFile.Example() };
            for (var r = 0; r < 7; r++)
            {
                // The example with every position target moved by up to 15 cm.
                var moved = EffectorFile.Example();
                for (var i = 0; i < moved.Count; i++)
                {
                    if (moved[i].Kind == EffectorKind.Position)
                    {
                        var target = moved[i].Target;
                        target.X += 0.15f * (2f * (float)random.NextDouble() - 1f);
                        target.Y += 0.15f * (2f * (float)random.NextDouble() - 1f);
                        target.Z += 0.15f * (2f * (float)random.NextDouble() - 1f);
                        moved[i] = moved[i].WithTarget(target);
                    }
                }
                requests.Add(moved);
            }
            var skeleton = _server.Skeleton;
            var positions = new Vector3[skeleton.JointCount];
            var rotations = new Quaternion[skeleton.JointCount];
            var worstPosition = 0.0;
            var worstRotation = 0.0;
            for (var r = 0; r < requests.Count; r++)
            {
                // Half the requests with refinement, half without: both paths' FK must agree.
                var pose = _server.Solve(requests[r], refineIterations: r % 2 == 0 ? -1 : 10, sequence: (ulong)(r + 1));
                Assert.NotNull(pose.GlobalPositions);
                Assert.NotNull(pose.GlobalRotations);
                ForwardKinematics.Compute(skeleton, pose.RootPosition, pose.LocalRotations, positions, rotations);
                for (var j = 0; j < skeleton.JointCount; j++)
                {
                    MathAssert.Near(pose.GlobalPositions![j], positions[j], 1e-5, $"request {r}, joint {skeleton.JointNames[j]}");
                    MathAssert.Near(pose.GlobalRotations![j], rotations[j], 1e-4, $"request {r}, joint {skeleton.JointNames[j]} rotation");
                    worstPosition = Math.Max(worstPosition, Vector3.Distance(pose.GlobalPositions[j], positions[j]));
                    worstRotation = Math.Max(worstRotation, MathAssert.AngleBetween(pose.GlobalRotations[j], rotations[j]));
                }
            }
            _output.WriteLine($"{requests.Count} solves: worst position difference {worstPosition:E2} m, worst rotation difference {worstRotation:E2} rad");
        }
    }
}
