using System;
using System.Collections.Generic;
using System.Linq;
using System.Numerics;
using ProtoRes.Posing.Kinematics;
using ProtoRes.Posing.Retargeting;
using ProtoRes.Posing.Tests.Support;
using Xunit;
using Xunit.Abstractions;

namespace ProtoRes.Posing.Tests.Retargeting
{
    /// <summary>
    /// Pins on a synthetic Unity-convention humanoid → effectors → the real server with
    /// refinement → retarget → the rig's own FK in Unity space: where do the pinned bones land?
    /// </summary>
    public class RetargetingEndToEndTests : IClassFixture<KinematicsServerFixture>
    {
        private const int RefineIterations = 20;
        private readonly KinematicsServerFixture _server;
        private readonly ITestOutputHelper _output;

        public RetargetingEndToEndTests(KinematicsServerFixture server, ITestOutputHelper output)
        {
            _server = server;
            _output = output;
        }

        [Theory]
        [InlineData(false)]
        [InlineData(true)]
        public void StrictPinsLandWithinAMillimetreOnAProportionalRig(bool aPose)
        {
            var options = new SyntheticRigOptions { Scale = 1.3f, RandomAxes = new Random(51), ExtraBones = true };
            if (aPose) options.ArmsDownDegrees = 40f;
            var rig = SyntheticRigs.FromServerSkeleton(_server.Skeleton, JointMap.CmuDefault, options);
            var residuals = SolveAndMeasure(rig, 1.3f);
            foreach (var (pin, distance) in residuals.Positions)
                Assert.True(distance < 1e-3, $"{pin} lands {distance * 1000:F3} mm from its target (allowed 1 mm)");
            foreach (var (pin, degrees) in residuals.Angles)
                Assert.True(degrees < 2.0, $"{pin} is {degrees:F3}° off (allowed 2°)");
        }

        [Fact]
        public void TheResidualOnANonProportionalRigIsReported()
        {
            // Forearms and hands 15% longer, shins 10% shorter: the server solves its own proportions, so
            // the pinned bones miss by about the length difference (a limb IK pass on the rig would close it).
            var options = new SyntheticRigOptions { Scale = 1.1f, RandomAxes = new Random(52), ExtraBones = true };
            foreach (var joint in new[] { "lForeArm", "rForeArm", "lHand", "rHand" }) options.LengthFactors[joint] = 1.15f;
            foreach (var joint in new[] { "lFoot", "rFoot" }) options.LengthFactors[joint] = 0.9f;
            var rig = SyntheticRigs.FromServerSkeleton(_server.Skeleton, JointMap.CmuDefault, options);
            var residuals = SolveAndMeasure(rig, 1.1f);
            foreach (var (pin, distance) in residuals.Positions)
            {
                Assert.False(double.IsNaN(distance) || double.IsInfinity(distance), $"{pin}: residual {distance}");
                Assert.True(distance < 0.2, $"{pin} lands {distance:F3} m from its target");
            }
            foreach (var (pin, degrees) in residuals.Angles)
                Assert.True(degrees < 30.0, $"{pin} is {degrees:F1}° off");
        }

        private sealed class Residuals
        {
            public List<(string Pin, double Metres)> Positions { get; } = new List<(string, double)>();
            public List<(string Pin, double Degrees)> Angles { get; } = new List<(string, double)>();
        }

        /// <summary>Pins in the character's space (feet position + rotation, both hands' positions, a head look-at), solved and measured.</summary>
        private Residuals SolveAndMeasure(HumanoidRig rig, float characterScale)
        {
            var retargeter = new Retargeter(_server.Skeleton, rig, JointMap.CmuDefault);
            int Bone(string name) => rig.IndexOf(name);
            var rest = rig.RestWorldPositions;
            var yawLeft = Quaternion.CreateFromAxisAngle(Vector3.UnitY, 10f * (float)Math.PI / 180f);
            var yawRight = Quaternion.CreateFromAxisAngle(Vector3.UnitY, -8f * (float)Math.PI / 180f);
            var k = characterScale;
            // Unity: the character's right side is +X, forward +Z; the rig stands on y = 0.
            var pins = new List<PosingPin>
            {
                PosingPin.ForPosition("LeftFoot", rest[Bone("LeftFoot")] + k * new Vector3(-0.03f, 0f, 0.08f)),
                PosingPin.ForRotation("LeftFoot", Quaternion.Normalize(yawLeft * retargeter.ToCharacterRotation(Bone("LeftFoot"), Quaternion.Identity))),
                PosingPin.ForPosition("RightFoot", rest[Bone("RightFoot")] + k * new Vector3(0.03f, 0f, -0.06f)),
                PosingPin.ForRotation("RightFoot", Quaternion.Normalize(yawRight * retargeter.ToCharacterRotation(Bone("RightFoot"), Quaternion.Identity))),
                PosingPin.ForPosition("RightHand", k * new Vector3(0.30f, 1.40f, 0.40f)),
                PosingPin.ForPosition("LeftHand", k * new Vector3(-0.28f, 0.95f, 0.15f)),
                PosingPin.ForLookAt("Head", k * new Vector3(0.3f, 1.6f, 2f), retargeter.ToBoneLookDirection(Bone("Head"), Vector3.UnitZ)),
            };
            var effectors = pins.Select(retargeter.ToServer).ToList();
            var pose = _server.Solve(effectors, RefineIterations);
            // What this pose ran: up to the count asked for, fewer once its effectors were met.
            Assert.InRange(pose.RefineIterations, 1, RefineIterations);

            var retargeted = retargeter.Apply(pose);
            var positions = PreciseKinematics.RigPositions(rig, retargeted);
            var (_, rotations) = RigForwardKinematics.Compute(rig, retargeted);
            var serverPositions = new Vector3[_server.Skeleton.JointCount];
            var serverRotations = new Quaternion[_server.Skeleton.JointCount];
            ForwardKinematics.Compute(_server.Skeleton, pose.RootPosition, pose.LocalRotations, serverPositions, serverRotations);

            var result = new Residuals();
            _output.WriteLine($"rig: {rig.BoneCount} bones, s = {retargeter.Scale:F5} (server hip height {retargeter.ServerHipHeight:F4} m, rig {retargeter.RigHipHeight:F4} m)");
            foreach (var (pin, effector) in pins.Zip(effectors))
            {
                var bone = Bone(pin.Bone);
                var joint = _server.Skeleton.IndexOf(effector.JointName!);
                switch (pin.Kind)
                {
                    case PinKind.Position:
                    {
                        var landed = new Vector3((float)positions[bone, 0], (float)positions[bone, 1], (float)positions[bone, 2]);
                        var distance = Distance(positions, bone, pin.Target);
                        var serverTarget = effector.Target;
                        var serverDistance = Vector3.Distance(serverTarget, serverPositions[joint]);
                        _output.WriteLine($"{pin}: Unity residual {distance * 1000:F3} mm (landed {landed}, target {pin.Target}); server residual {serverDistance * 1000:F3} mm");
                        result.Positions.Add((pin.ToString(), distance));
                        break;
                    }
                    case PinKind.Rotation:
                    {
                        var degrees = MathAssert.AngleBetween(pin.Rotation, rotations[bone]) * 180 / Math.PI;
                        _output.WriteLine($"{pin}: Unity residual {degrees:F4}°");
                        result.Angles.Add((pin.ToString(), degrees));
                        break;
                    }
                    case PinKind.LookAt:
                    {
                        var origin = new Vector3((float)positions[bone, 0], (float)positions[bone, 1], (float)positions[bone, 2]);
                        var looking = Vector3.Transform(pin.LocalDirection, rotations[bone]);
                        var degrees = MathAssert.AngleDegrees(pin.Target - origin, looking);
                        _output.WriteLine($"{pin}: Unity residual {degrees:F4}°");
                        result.Angles.Add((pin.ToString(), degrees));
                        break;
                    }
                }
            }
            return result;
        }

        private static double Distance(double[,] positions, int bone, Vector3 target)
        {
            var dx = positions[bone, 0] - target.X;
            var dy = positions[bone, 1] - target.Y;
            var dz = positions[bone, 2] - target.Z;
            return Math.Sqrt(dx * dx + dy * dy + dz * dz);
        }
    }
}
