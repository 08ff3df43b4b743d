using System;
using System.Collections.Generic;
using System.Numerics;
using ProtoRes.Posing.Client;
using ProtoRes.Posing.Kinematics;
using ProtoRes.Posing.Retargeting;
using ProtoRes.Posing.Tests.Support;
using Xunit;
using Xunit.Abstractions;

namespace ProtoRes.Posing.Tests.Retargeting
{
    /// <summary>Retargeting on synthetic rigs, pure math (no server).</summary>
    public class RetargeterTests
    {
        private const double DirectionToleranceDegrees = 1e-4;
        private readonly ITestOutputHelper _output;

        public RetargeterTests(ITestOutputHelper output) => _output = output;

        public static IEnumerable<object[]> Rigs()
        {
            yield return new object[] { "plain" };
            yield return new object[] { "random axes" };
            yield return new object[] { "1.3x, random axes, extra bones" };
            yield return new object[] { "A-pose 40°, 1.3x, random axes, extra bones" };
            yield return new object[] { "long arms, short shins, random axes" };
        }

        public static IEnumerable<object[]> ProportionalRigs()
        {
            foreach (var rig in Rigs())
                if (IsProportional((string)rig[0]))
                    yield return rig;
        }

        private static HumanoidRig MakeRig(string kind, int seed)
        {
            var options = new SyntheticRigOptions();
            if (kind.Contains("random axes")) options.RandomAxes = new Random(seed);
            if (kind.Contains("1.3x")) options.Scale = 1.3f;
            if (kind.Contains("extra bones")) options.ExtraBones = true;
            if (kind.Contains("A-pose")) options.ArmsDownDegrees = 40f;
            if (kind.Contains("long arms"))
            {
                foreach (var joint in new[] { "lForeArm", "rForeArm", "lHand", "rHand" }) options.LengthFactors[joint] = 1.25f;
                foreach (var joint in new[] { "lFoot", "rFoot" }) options.LengthFactors[joint] = 0.9f;
            }
            return SyntheticRigs.FromServerSkeleton(CmuSkeleton.Create(), JointMap.CmuDefault, options);
        }

        private static bool IsProportional(string kind) => !kind.Contains("long arms");

        [Theory]
        [MemberData(nameof(Rigs))]
        public void MappedBoneDirectionsEqualTheServers(string kind)
        {
            var skeleton = CmuSkeleton.Create();
            var rig = MakeRig(kind, 31);
            var retargeter = new Retargeter(skeleton, rig, JointMap.CmuDefault);
            var random = new Random(32);
            var worst = 0.0;
            var worstBone = "";
            var checkedBones = 0;
            for (var sample = 0; sample < 50; sample++)
            {
                var pose = SyntheticRigs.RandomServerPose(skeleton, random);
                var serverPositions = PreciseKinematics.ServerPositions(skeleton, pose.RootPosition, pose.LocalRotations);
                var positions = PreciseKinematics.RigPositions(rig, retargeter.Apply(pose));
                foreach (var (joint, child) in MappedBonePairs(skeleton))
                {
                    var bone = retargeter.BoneOfJoint(joint);
                    var childBone = retargeter.BoneOfJoint(child);
                    var angle = PreciseKinematics.AngleDegrees(serverPositions, joint, child, true, positions, bone, childBone);
                    if (angle > worst) worstBone = rig.Bones[bone].Name;
                    worst = Math.Max(worst, angle);
                    checkedBones++;
                    Assert.True(angle < DirectionToleranceDegrees,
                        $"{kind}: bone {rig.Bones[bone].Name} → {rig.Bones[childBone].Name} points {angle:G4}° away from the server's {skeleton.JointNames[joint]} → {skeleton.JointNames[child]}");
                }
            }
            _output.WriteLine($"{kind}: {checkedBones} bone directions, worst {worst:E2}° ({worstBone})");
        }

        [Theory]
        [MemberData(nameof(ProportionalRigs))] // other proportions cannot: see the end-to-end residual
        public void AProportionalRigReproducesTheServersPositionsScaled(string kind)
        {
            var skeleton = CmuSkeleton.Create();
            var rig = MakeRig(kind, 33);
            var retargeter = new Retargeter(skeleton, rig, JointMap.CmuDefault);
            var expectedScale = kind.Contains("1.3x") ? 1f / 1.3f : 1f;
            Assert.Equal(expectedScale, retargeter.Scale, 5);
            var random = new Random(34);
            var serverPositions = new Vector3[skeleton.JointCount];
            var serverRotations = new Quaternion[skeleton.JointCount];
            var reuse = new RetargetedPose(rig.BoneCount);
            var worst = 0.0;
            for (var sample = 0; sample < 50; sample++)
            {
                var pose = SyntheticRigs.RandomServerPose(skeleton, random);
                ForwardKinematics.Compute(skeleton, pose.RootPosition, pose.LocalRotations, serverPositions, serverRotations);
                var retargeted = retargeter.Apply(pose, reuse);
                Assert.Same(reuse, retargeted);
                var (positions, rotations) = RigForwardKinematics.Compute(rig, retargeted);
                for (var j = 0; j < skeleton.JointCount; j++)
                {
                    var bone = rig.IndexOf(BoneName(j));
                    var expected = CoordinateFrames.ToUnity(serverPositions[j]) / retargeter.Scale;
                    MathAssert.Near(expected, positions[bone], 2e-6, $"{kind}: {rig.Bones[bone].Name}");
                    // The pose's own world arrays agree with the independent FK.
                    MathAssert.Near(positions[bone], retargeted.WorldPositions[bone], 2e-6, "WorldPositions");
                    MathAssert.Near(rotations[bone], retargeted.WorldRotations[bone], 1e-5, "WorldRotations");
                    worst = Math.Max(worst, Vector3.Distance(expected, positions[bone]));
                }
            }
            _output.WriteLine($"{kind}: worst position error {worst:E2} m");
        }

        [Theory]
        [MemberData(nameof(Rigs))]
        public void UnmappedBonesKeepTheirRestLocalRotation(string kind)
        {
            var skeleton = CmuSkeleton.Create();
            var rig = MakeRig(kind, 35);
            var retargeter = new Retargeter(skeleton, rig, JointMap.CmuDefault);
            var pose = retargeter.Apply(SyntheticRigs.RandomServerPose(skeleton, new Random(36)));
            var unmapped = 0;
            for (var b = 0; b < rig.BoneCount; b++)
            {
                if (retargeter.JointOfBone(b) >= 0) continue;
                unmapped++;
                MathAssert.Near(rig.Bones[b].RestLocalRotation, pose.LocalRotations[b], 1e-6, rig.Bones[b].Name);
            }
            Assert.Equal(kind.Contains("extra bones") ? 5 : 2, unmapped); // toes (+ Armature, UpperChest, twist)
        }

        [Fact]
        public void TheServersRestPoseGivesATPoseRigItsRestAndAnAPoseRigTheTPose()
        {
            var skeleton = CmuSkeleton.Create();
            var rest = new Quaternion[skeleton.JointCount];
            for (var j = 0; j < rest.Length; j++) rest[j] = Quaternion.Identity;
            var restPose = new SolvedPose(1, 0, new Vector3(0f, 0.9f, 0f), rest);

            var tPose = MakeRig("1.3x, random axes, extra bones", 37);
            var tRetargeter = new Retargeter(skeleton, tPose, JointMap.CmuDefault);
            var applied = tRetargeter.Apply(restPose);
            for (var b = 0; b < tPose.BoneCount; b++)
            {
                MathAssert.Near(tPose.Bones[b].RestLocalRotation, applied.LocalRotations[b], 1e-5, tPose.Bones[b].Name);
                MathAssert.Near(Quaternion.Identity, tRetargeter.RestAlignment(b), 1e-5, tPose.Bones[b].Name + " alignment");
            }

            var aPose = MakeRig("A-pose 40°, 1.3x, random axes, extra bones", 37);
            var aRetargeter = new Retargeter(skeleton, aPose, JointMap.CmuDefault);
            foreach (var name in new[] { "LeftUpperArm", "RightUpperArm", "LeftLowerArm", "RightLowerArm" })
            {
                var bone = aPose.IndexOf(name);
                var degrees = MathAssert.AngleBetween(Quaternion.Identity, aRetargeter.RestAlignment(bone)) * 180 / Math.PI;
                // 40° about Z, less along the shortest arc where the CMU bone has a Z component
                // (upper arm 0.0049/0.28 m: 39.99°; forearm→hand 0.071/0.24 m: 38.1°).
                var expected = MathAssert.AngleDegrees(RotateZ(ServerBone(skeleton, name), 40f), ServerBone(skeleton, name));
                Assert.True(Math.Abs(degrees - expected) < 1e-3, $"{name}: alignment {degrees}°, want {expected}°");
                Assert.InRange(degrees, 38.0, 40.0);
            }
            // With the server at rest the A-pose rig's arms are where the T-pose rig's are.
            var (tPositions, _) = RigForwardKinematics.Compute(tPose, applied);
            var (aPositions, _) = RigForwardKinematics.Compute(aPose, aRetargeter.Apply(restPose));
            foreach (var name in new[] { "LeftHand", "RightHand", "LeftLowerArm", "Head", "LeftFoot" })
                MathAssert.Near(tPositions[tPose.IndexOf(name)], aPositions[aPose.IndexOf(name)], 2e-6, name);
        }

        [Theory]
        [MemberData(nameof(Rigs))]
        public void EffectorRoundTripsAreExact(string kind)
        {
            var skeleton = CmuSkeleton.Create();
            var rig = MakeRig(kind, 39);
            var retargeter = new Retargeter(skeleton, rig, JointMap.CmuDefault);
            var random = new Random(40);
            for (var sample = 0; sample < 200; sample++)
            {
                var bone = retargeter.BoneOfJoint(random.Next(skeleton.JointCount));
                if (bone < 0) continue; // toes
                var name = rig.Bones[bone].Name;

                var point = new Vector3(SyntheticRigs.Gaussian(random), 1f + SyntheticRigs.Gaussian(random), SyntheticRigs.Gaussian(random));
                var position = retargeter.ToServer(PosingPin.ForPosition(name, point, looseness: 0.9f, weight: 0.25f));
                Assert.Equal(skeleton.JointNames[retargeter.JointOfBone(bone)], position.JointName);
                Assert.Equal(EffectorKind.Position, position.Kind);
                var serverPoint = position.Target;
                MathAssert.Near(CoordinateFrames.ToServer(point) * retargeter.Scale, serverPoint, 1e-6, "p_s = s C(p)");
                MathAssert.Near(point, retargeter.ToCharacterPoint(serverPoint), 1e-6, $"{name} position round trip");
                Assert.Equal(ToleranceCurve.ToleranceFromSlider(0.9f) * retargeter.Scale, position.Tolerance, 6);
                Assert.Equal(0.25f, position.Weight);

                var rotation = SyntheticRigs.RandomRotation(random);
                var rotationEffector = retargeter.ToServer(PosingPin.ForRotation(name, rotation, looseness: 0.5f));
                Assert.Equal(EffectorKind.Rotation, rotationEffector.Kind);
                var serverRotation = rotationEffector.Rotation;
                MathAssert.Near(rotation, retargeter.ToCharacterRotation(bone, serverRotation), 1e-6, $"{name} rotation round trip");
                Assert.Equal(ToleranceCurve.ToleranceFromSlider(0.5f), rotationEffector.Tolerance); // radians: not scaled

                var localDirection = Vector3.Normalize(new Vector3(SyntheticRigs.Gaussian(random), SyntheticRigs.Gaussian(random), SyntheticRigs.Gaussian(random)));
                var lookEffector = retargeter.ToServer(PosingPin.ForLookAt(name, point, localDirection, looseness: 0.8f));
                Assert.Equal(ToleranceCurve.ToleranceFromSlider(0.8f) * retargeter.Scale, lookEffector.Tolerance, 6); // noise on the target: metres
                Assert.Equal(EffectorKind.LookAt, lookEffector.Kind);
                var serverDirection = lookEffector.LocalDirection;
                Assert.Equal(1f, serverDirection.Length(), 5);
                MathAssert.Near(localDirection, retargeter.ToBoneLookDirection(bone, serverDirection), 1e-6, $"{name} look direction round trip");
                MathAssert.Near(serverPoint, lookEffector.Target, 0, "look target");
            }
        }

        [Theory]
        [MemberData(nameof(Rigs))]
        public void ASolvedPoseThatMeetsTheEffectorsMeetsThePinsInUnity(string kind)
        {
            // A server pose whose joint has exactly the effector's world rotation puts the bone at
            // exactly the pin's rotation, and its look-at direction on the pin's line of sight.
            var skeleton = CmuSkeleton.Create();
            var rig = MakeRig(kind, 41);
            var retargeter = new Retargeter(skeleton, rig, JointMap.CmuDefault);
            var random = new Random(42);
            var serverPositions = new Vector3[skeleton.JointCount];
            var serverRotations = new Quaternion[skeleton.JointCount];
            for (var sample = 0; sample < 100; sample++)
            {
                var pose = SyntheticRigs.RandomServerPose(skeleton, random);
                ForwardKinematics.Compute(skeleton, pose.RootPosition, pose.LocalRotations, serverPositions, serverRotations);
                var joint = random.Next(skeleton.JointCount);
                var bone = retargeter.BoneOfJoint(joint);
                if (bone < 0) continue;
                var name = rig.Bones[bone].Name;

                // Rotation: choose the pin, give the joint the effector's rotation (via its local rotation).
                var pinRotation = SyntheticRigs.RandomRotation(random);
                var effector = retargeter.ToServer(PosingPin.ForRotation(name, pinRotation));
                var g = effector.Rotation;
                var local = (Quaternion[])((Quaternion[])pose.LocalRotations).Clone();
                var parentWorld = skeleton.Parents[joint] >= 0 ? serverRotations[skeleton.Parents[joint]] : Quaternion.Identity;
                local[joint] = Quaternion.Inverse(parentWorld) * g;
                var met = new SolvedPose(1, 0, pose.RootPosition, local);
                var (_, rotations) = RigForwardKinematics.Compute(rig, retargeter.Apply(met));
                MathAssert.Near(pinRotation, rotations[bone], 1e-5, $"{kind}: {name} rotation");

                // Look-at: the bone's local direction, in Unity, is the server's direction, converted.
                var localDirection = Vector3.Normalize(new Vector3(SyntheticRigs.Gaussian(random), SyntheticRigs.Gaussian(random), SyntheticRigs.Gaussian(random)));
                var look = retargeter.ToServer(PosingPin.ForLookAt(name, Vector3.Zero, localDirection));
                var serverDirection = look.LocalDirection;
                var serverWorld = Vector3.Transform(serverDirection, g);
                var rigWorld = Vector3.Transform(localDirection, rotations[bone]);
                Assert.True(MathAssert.AngleDegrees(CoordinateFrames.ToUnity(serverWorld), rigWorld) < 1e-3,
                    $"{kind}: {name} looks {MathAssert.AngleDegrees(CoordinateFrames.ToUnity(serverWorld), rigWorld)}° off");
            }
        }

        [Fact]
        public void TheHipsPositionFollowsTheRootThroughAnArmatureParent()
        {
            var skeleton = CmuSkeleton.Create();
            var rig = MakeRig("1.3x, random axes, extra bones", 43); // Hips under a rotated "Armature"
            var retargeter = new Retargeter(skeleton, rig, JointMap.CmuDefault);
            var hips = rig.IndexOf("Hips");
            Assert.Equal(hips, retargeter.HipsBoneIndex);
            Assert.Equal(rig.IndexOf("Armature"), rig.Bones[hips].ParentIndex);
            var pose = SyntheticRigs.RandomServerPose(skeleton, new Random(44));
            var applied = retargeter.Apply(pose);
            var (positions, _) = RigForwardKinematics.Compute(rig, applied);
            MathAssert.Near(CoordinateFrames.ToUnity(pose.RootPosition) * 1.3f, positions[hips], 1e-5, "hips");
            Assert.Equal(pose.Sequence, applied.Sequence);
        }

        [Fact]
        public void ApplyWithAReusedPoseAllocatesNothing()
        {
            var skeleton = CmuSkeleton.Create();
            var rig = MakeRig("A-pose 40°, 1.3x, random axes, extra bones", 45);
            var retargeter = new Retargeter(skeleton, rig, JointMap.CmuDefault);
            var pose = SyntheticRigs.RandomServerPose(skeleton, new Random(46));
            var reuse = new RetargetedPose(rig.BoneCount);
            for (var i = 0; i < 10; i++) retargeter.Apply(pose, reuse); // warm up
            var before = GC.GetAllocatedBytesForCurrentThread();
            for (var i = 0; i < 1000; i++) retargeter.Apply(pose, reuse);
            var allocated = GC.GetAllocatedBytesForCurrentThread() - before;
            Assert.Equal(0, allocated);
        }

        [Fact]
        public void BadPinsAreRefusedWithTheReason()
        {
            var skeleton = CmuSkeleton.Create();
            var rig = MakeRig("1.3x, random axes, extra bones", 47);
            var retargeter = new Retargeter(skeleton, rig, JointMap.CmuDefault);
            Assert.Contains("no bone 'Tail'", Assert.Throws<ArgumentException>(() => retargeter.ToServer(PosingPin.ForPosition("Tail", Vector3.Zero))).Message);
            Assert.Contains("follows no server joint", Assert.Throws<ArgumentException>(() => retargeter.ToServer(PosingPin.ForPosition("UpperChest", Vector3.Zero))).Message);
            Assert.Contains("position-only point of joint 'lToe'",
                Assert.Throws<ArgumentException>(() => retargeter.ToServer(PosingPin.ForRotation("LeftToes", Quaternion.Identity))).Message);
            Assert.Contains("weight", Assert.Throws<ArgumentException>(() => retargeter.ToServer(PosingPin.ForPosition("LeftHand", Vector3.Zero, weight: 1.5f))).Message);
            Assert.Contains("NaN", Assert.Throws<ArgumentException>(() => retargeter.ToServer(PosingPin.ForPosition("LeftHand", Vector3.Zero, looseness: float.NaN))).Message);
            Assert.Contains("not finite", Assert.Throws<ArgumentException>(() => retargeter.ToServer(PosingPin.ForPosition("LeftHand", new Vector3(float.NaN, 0, 0)))).Message);
            Assert.Contains("zero", Assert.Throws<ArgumentException>(() => retargeter.ToServer(PosingPin.ForRotation("LeftHand", new Quaternion(0, 0, 0, 0)))).Message);
            Assert.Contains("zero", Assert.Throws<ArgumentException>(() => retargeter.ToServer(PosingPin.ForLookAt("Head", Vector3.One, Vector3.Zero))).Message);
            // A toe point takes position pins: they become effectors on the server's toe tip.
            var toe = retargeter.ToServer(PosingPin.ForPosition("LeftToes", new Vector3(-0.1f, 0f, 0.2f)));
            Assert.Equal("lToe", toe.JointName);
        }

        // The server's rest bone from the joint of `boneName` to its arm child (upper arm → forearm, forearm → hand).
        private static Vector3 ServerBone(ServerSkeleton skeleton, string boneName)
        {
            var side = boneName.StartsWith("Left", StringComparison.Ordinal) ? "l" : "r";
            var child = boneName.EndsWith("UpperArm", StringComparison.Ordinal) ? "ForeArm" : "Hand";
            return skeleton.RestOffsets[skeleton.IndexOf(side + child)];
        }

        private static Vector3 RotateZ(Vector3 v, float degrees) =>
            Vector3.Transform(v, Quaternion.CreateFromAxisAngle(Vector3.UnitZ, degrees * (float)Math.PI / 180f));

        private static IEnumerable<(int Joint, int Child)> MappedBonePairs(ServerSkeleton skeleton)
        {
            // Every server bone between two joints that both have bone entries (toes are points).
            for (var j = 1; j < skeleton.JointCount; j++)
            {
                var name = skeleton.JointNames[j];
                if (name == "lToe" || name == "rToe") continue;
                yield return (skeleton.Parents[j], j);
            }
        }

        private static string BoneName(int joint)
        {
            var map = JointMap.CmuDefault;
            var name = CmuSkeleton.Create().JointNames[joint];
            return map.Bones.TryGetValue(name, out var bone) ? bone : map.Points[name];
        }
    }
}
