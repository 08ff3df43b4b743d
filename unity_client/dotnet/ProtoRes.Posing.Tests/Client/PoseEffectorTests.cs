using System;
using System.Collections.Generic;
using System.Linq;
using System.Numerics;
using System.Threading.Tasks;
using Grpc.Core;
using ProtoRes.Posing.Client;
using Protores.V1;
using Xunit;
using Quaternion = System.Numerics.Quaternion;

namespace ProtoRes.Posing.Tests.Client
{
    /// <summary>
    /// <see cref="PoseEffector"/>: the factories, the one mapping to the wire, and the checks,
    /// held against what the real server accepts.
    /// </summary>
    public class PoseEffectorTests : IClassFixture<PoseServerFixture>
    {
        // Wire field -> PoseEffector property where the names differ.
        private static readonly Dictionary<string, string> PropertyOfField = new Dictionary<string, string>
        {
            ["joint_index"] = nameof(PoseEffector.JointIndex),
            ["joint_name"] = nameof(PoseEffector.JointName),
            ["type"] = nameof(PoseEffector.Kind),
            ["target_position"] = nameof(PoseEffector.Target),
            ["rotation"] = nameof(PoseEffector.Rotation),
            ["look_at_direction"] = nameof(PoseEffector.LocalDirection),
            ["tolerance"] = nameof(PoseEffector.Tolerance),
            ["weight"] = nameof(PoseEffector.Weight),
        };

        private readonly PoseServerFixture _fixture;

        public PoseEffectorTests(PoseServerFixture fixture)
        {
            _fixture = fixture;
        }

        [Fact]
        public void EveryWireFieldOfEffectorHasAPoseEffectorProperty()
        {
            var missing = Effector.Descriptor.Fields.InDeclarationOrder()
                .Where(f => !PropertyOfField.TryGetValue(f.Name, out var name) || typeof(PoseEffector).GetProperty(name) == null)
                .Select(f => f.Name).ToList();
            Assert.True(missing.Count == 0, "Effector fields PoseEffector cannot express: " + string.Join(", ", missing));
        }

        [Fact]
        public void TheFactoriesMapToTheServerFrameMessage()
        {
            var position = EffectorFactory.Position("lHand", new Vector3(0.25f, 0.85f, 0.05f), 0.02f).ToMessage();
            Assert.Equal(Effector.JointOneofCase.JointName, position.JointCase);
            Assert.Equal("lHand", position.JointName);
            Assert.Equal(EffectorType.Position, position.Type);
            Assert.Equal(new Vec3 { X = 0.25f, Y = 0.85f, Z = 0.05f }, position.TargetPosition);
            Assert.Null(position.Rotation);
            Assert.Null(position.LookAtDirection);
            Assert.Equal(0.02f, position.Tolerance);
            Assert.False(position.HasWeight); // unset: the server's default, 1

            var rotation = EffectorFactory.Rotation("hip", new Quaternion(0f, 0.1305f, 0f, 0.9914f), weight: 0.5f).ToMessage();
            Assert.Equal(EffectorType.Rotation, rotation.Type);
            Assert.Equal(new Protores.V1.Quaternion { X = 0f, Y = 0.1305f, Z = 0f, W = 0.9914f }, rotation.Rotation);
            Assert.Null(rotation.TargetPosition);
            Assert.Equal(0f, rotation.Tolerance);
            Assert.True(rotation.HasWeight);
            Assert.Equal(0.5f, rotation.Weight);

            var look = EffectorFactory.LookAt("head", new Vector3(0f, 1.5f, 2f), Vector3.UnitZ, 0.1f, 2f).ToMessage();
            Assert.Equal(EffectorType.LookAt, look.Type);
            Assert.Equal(new Vec3 { X = 0f, Y = 1.5f, Z = 2f }, look.TargetPosition);
            Assert.Equal(new Vec3 { X = 0f, Y = 0f, Z = 1f }, look.LookAtDirection);
            Assert.Equal(0.1f, look.Tolerance);
            Assert.Equal(2f, look.Weight);

            var byIndex = EffectorFactory.Position("#", Vector3.One).WithJointIndex(7);
            Assert.Null(byIndex.JointName);
            Assert.Equal(7, byIndex.JointIndex);
            Assert.Equal(Effector.JointOneofCase.JointIndex, byIndex.ToMessage().JointCase);
            Assert.Equal(7u, byIndex.ToMessage().JointIndex);
            Assert.Equal("rHand", byIndex.WithJoint("rHand").ToMessage().JointName);
        }

        [Fact]
        public void EachMessageIsFresh()
        {
            // A request owns its messages: changing one cannot reach the effector or another request.
            var effector = EffectorFactory.Position("lHand", Vector3.One);
            var first = effector.ToMessage();
            first.TargetPosition.X = 5f;
            Assert.Equal(1f, effector.ToMessage().TargetPosition.X);
            Assert.Equal(Vector3.One, effector.Target);
        }

        [Fact]
        public void WithMethodsReturnCopiesAndLeaveTheOriginal()
        {
            var original = EffectorFactory.LookAt("head", new Vector3(1f, 2f, 3f), Vector3.UnitZ, 0.1f);
            var moved = original.WithTarget(new Vector3(4f, 5f, 6f)).WithLocalDirection(Vector3.UnitX).WithTolerance(0.2f).WithWeight(0.3f);
            Assert.Equal(new Vector3(1f, 2f, 3f), original.Target);
            Assert.Equal(Vector3.UnitZ, original.LocalDirection);
            Assert.Equal(0.1f, original.Tolerance);
            Assert.Null(original.Weight);
            Assert.Equal(EffectorKind.LookAt, moved.Kind);
            Assert.Equal("head", moved.JointName);
            Assert.Equal(new Vector3(4f, 5f, 6f), moved.Target);
            Assert.Equal(Vector3.UnitX, moved.LocalDirection);
            Assert.Equal(0.2f, moved.Tolerance);
            Assert.Equal(0.3f, moved.Weight);
            Assert.Null(moved.WithWeight(null).Weight);

            var rotation = EffectorFactory.Rotation("hip", Quaternion.Identity);
            Assert.Equal(Vector3.Zero, rotation.Target);
            Assert.Throws<InvalidOperationException>(() => rotation.WithTarget(Vector3.One));
            Assert.Throws<InvalidOperationException>(() => original.WithRotation(Quaternion.Identity));
            Assert.Throws<InvalidOperationException>(() => rotation.WithLocalDirection(Vector3.UnitZ));
            Assert.Equal(new Quaternion(0f, 1f, 0f, 0f), rotation.WithRotation(new Quaternion(0f, 1f, 0f, 0f)).Rotation);
            Assert.Equal("Rotation hip (0, 0, 0, 1) tolerance 0", rotation.ToString());
            Assert.Equal("LookAt head (4, 5, 6) along (1, 0, 0) tolerance 0.2 weight 0.3", moved.ToString());
        }

        public static IEnumerable<object[]> BadValues()
        {
            var far = PoseEffector.MaxMagnitude * 1.01f;
            yield return Case("joint", () => EffectorFactory.Position("", Vector3.Zero));
            yield return Case("joint", () => EffectorFactory.Rotation(null!, Quaternion.Identity));
            yield return Case("jointIndex", () => EffectorFactory.Position("lHand", Vector3.Zero).WithJointIndex(-1));
            yield return Case("target", () => EffectorFactory.Position("lHand", new Vector3(float.NaN, 0f, 0f)));
            yield return Case("target", () => EffectorFactory.Position("lHand", new Vector3(0f, float.PositiveInfinity, 0f)));
            yield return Case("target", () => EffectorFactory.Position("lHand", new Vector3(0f, 0f, -far)));
            yield return Case("target", () => EffectorFactory.LookAt("head", new Vector3(float.NaN, 0f, 0f), Vector3.UnitZ));
            yield return Case("target", () => EffectorFactory.Position("lHand", Vector3.Zero).WithTarget(new Vector3(far, 0f, 0f)));
            yield return Case("rotation", () => EffectorFactory.Rotation("hip", new Quaternion(0f, 0f, 0f, float.NaN)));
            yield return Case("localDirection", () => EffectorFactory.LookAt("head", Vector3.Zero, new Vector3(0f, float.NaN, 1f)));
            yield return Case("tolerance", () => EffectorFactory.Position("lHand", Vector3.Zero, -0.01f));
            yield return Case("tolerance", () => EffectorFactory.Position("lHand", Vector3.Zero, float.NaN));
            yield return Case("tolerance", () => EffectorFactory.Position("lHand", Vector3.Zero).WithTolerance(far));
            yield return Case("weight", () => EffectorFactory.Position("lHand", Vector3.Zero, weight: -0.5f));
            yield return Case("weight", () => EffectorFactory.Position("lHand", Vector3.Zero, weight: float.NaN));
            yield return Case("weight", () => EffectorFactory.Position("lHand", Vector3.Zero).WithWeight(float.PositiveInfinity));
        }

        private static object[] Case(string parameter, Func<PoseEffector> make) => new object[] { parameter, make };

        [Theory]
        [MemberData(nameof(BadValues))]
        public void ABadValueThrowsNamingItsParameter(string parameter, Func<PoseEffector> make)
        {
            var error = Assert.ThrowsAny<ArgumentException>(make);
            Assert.Equal(parameter, error.ParamName);
        }

        [Fact]
        public async Task TheLimitsAreTheServersOwn()
        {
            // What the client lets through the server solves; just past each limit the server
            // refuses too, so the client refuses nothing the server would take.
            using var client = await _fixture.ConnectAsync();
            var edge = new List<PoseEffector>(Poses.Reach(0.5))
            {
                EffectorFactory.Position("lHand", new Vector3(0f, PoseEffector.MaxMagnitude, 0f), PoseEffector.MaxMagnitude, 0f),
                EffectorFactory.Rotation("hip", new Quaternion(0f, 0f, 0f, PoseEffector.MaxMagnitude), weight: PoseEffector.MaxMagnitude),
            };
            var pose = await client.SolveAsync(edge, new SolveSettings(refineIterations: -1));
            Assert.Equal(19, pose.LocalRotations.Count);

            var past = PoseEffector.MaxMagnitude * 1.01f;
            var beyond = new (string Field, Action<Effector> Change)[]
            {
                ("target_position.y", e => e.TargetPosition.Y = past),
                ("tolerance", e => e.Tolerance = past),
                ("tolerance", e => e.Tolerance = -0.01f),
                ("weight", e => e.Weight = past),
                ("weight", e => e.Weight = -0.5f),
            };
            foreach (var (field, change) in beyond)
            {
                var request = PoseClient.BuildRequest(Poses.Reach(0.5), SolveSettings.Default, 1);
                change(request.Effectors[0]);
                var error = await Assert.ThrowsAsync<RpcException>(async () => await client.Stub.SolveAsync(request));
                Assert.Equal(StatusCode.InvalidArgument, error.StatusCode);
                Assert.Contains("effectors[0]." + field, error.Status.Detail);
            }
        }
    }
}
