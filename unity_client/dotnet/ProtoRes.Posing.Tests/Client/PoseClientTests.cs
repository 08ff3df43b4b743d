using System;
using System.Collections.Generic;
using System.Diagnostics;
using System.IO;
using System.Linq;
using System.Net.Http;
using System.Numerics;
using System.Text;
using System.Threading;
using System.Threading.Tasks;
using Grpc.Core;
using ProtoRes.Posing.Client;
using ProtoRes.Posing.Kinematics;
using ProtoRes.Posing.Tests.Support;
using Protores.V1;
using Xunit;

namespace ProtoRes.Posing.Tests.Client
{
    /// <summary>Unary use of <see cref="PoseClient"/> against one real server.</summary>
    public class PoseClientTests : IClassFixture<PoseServerFixture>
    {
        private readonly PoseServerFixture _fixture;

        public PoseClientTests(PoseServerFixture fixture)
        {
            _fixture = fixture;
        }

        [Fact]
        public async Task ConnectHandshakesAndReadsTheSkeleton()
        {
            using var client = await _fixture.ConnectAsync();
            Assert.Equal(1u, client.Info.ProtocolMajor);
            Assert.Equal("protores.v1/1", client.Info.ProtocolVersion);
            Assert.StartsWith("default-", client.Info.ModelId);
            Assert.Equal(19u, client.Info.NumJoints);
            Assert.Equal(19, client.Skeleton.JointCount);
            Assert.Equal(client.Info.JointNames, client.Skeleton.JointNames);
            Assert.Equal("hip", client.Skeleton.JointNames[0]);
            Assert.Equal(-1, client.Skeleton.Parents[0]);
        }

        private static PoseServerInfo Info(ServerInfo message) => PoseServerInfo.FromMessage(message);

        [Fact]
        public void HandshakeRefusesAnotherProtocolMajorNamingBothVersions()
        {
            ProtocolHandshake.Check(Info(new ServerInfo { ProtocolMajor = 1, ProtocolVersion = "protores.v1/1" }));
            var error = Assert.Throws<ProtocolMismatchException>(() => ProtocolHandshake.Check(
                Info(new ServerInfo { ProtocolMajor = 2, ProtocolVersion = "protores.v1/2" }), "http://127.0.0.1:1"));
            Assert.Equal(2u, error.ServerMajor);
            Assert.Equal(1u, error.ClientMajor);
            Assert.Contains("protores.v1/2", error.Message);
            Assert.Contains("protores.v1/1", error.Message);
            Assert.Contains("http://127.0.0.1:1", error.Message);
            // A server that only fills the number still gets a readable message.
            var bare = Assert.Throws<ProtocolMismatchException>(() => ProtocolHandshake.Check(Info(new ServerInfo { ProtocolMajor = 0 })));
            Assert.Contains("protores.v1/0", bare.Message);
        }

        [Fact]
        public async Task ConnectWithoutAHandlerIsAClearArgumentError()
        {
            var options = _fixture.Options();
            options.HttpHandler!.Dispose();
            options.HttpHandler = null;
            var error = await Assert.ThrowsAsync<ArgumentException>(() => PoseClient.ConnectAsync(options));
            Assert.Contains("HttpHandler is required", error.Message);
            Assert.Contains("SocketsHttpHandler", error.Message);
        }

        [Fact]
        public async Task ConnectToAClosedPortIsUnavailable()
        {
            var options = _fixture.Options(new Uri("http://127.0.0.1:" + ClosedPort()));
            var error = await Assert.ThrowsAsync<PoseServiceException>(() => PoseClient.ConnectAsync(options));
            Assert.Equal(StatusCode.Unavailable, error.StatusCode);
            Assert.Equal("GetInfo", error.Operation);
            Assert.Equal(options.Address.ToString(), error.Address);
            Assert.Contains("GetInfo at " + options.Address + " failed (Unavailable)", error.Message);
        }

        [Fact]
        public async Task ZeroQuaternionGetsInvalidArgumentWithTheServersFieldMessage()
        {
            using var client = await _fixture.ConnectAsync();
            var effectors = new List<PoseEffector>(Poses.Reach(0.5))
            {
                EffectorFactory.Rotation("hip", new System.Numerics.Quaternion(0, 0, 0, 0)),
            };
            Assert.Equal(3, effectors.FindIndex(e => e.Kind == EffectorKind.Rotation));
            var error = await Assert.ThrowsAsync<PoseServiceException>(() => client.SolveAsync(effectors));
            Assert.Equal(StatusCode.InvalidArgument, error.StatusCode);
            Assert.Contains("effectors[3].rotation: zero quaternion", error.Detail);
            Assert.Contains("InvalidArgument", error.Message);
            Assert.Contains("effectors[3].rotation: zero quaternion", error.Message);
        }

        [Fact]
        public async Task SolveAnswersWithTheFullPose()
        {
            using var client = await _fixture.ConnectAsync();
            var pose = await client.SolveAsync(Poses.Reach(0.5));
            Assert.Equal(19, pose.LocalRotations.Count);
            Assert.NotNull(pose.GlobalPositions);
            Assert.Equal(client.Info.ModelId, pose.ModelId);
            var rHand = client.Skeleton.IndexOf("rHand");
            // The strict hand target is met to within a few centimetres by the network alone.
            Assert.InRange(Vector3.Distance(pose.GlobalPositions![rHand], new Vector3(-0.30f, 1.40f, 0.40f)), 0f, 0.1f);
            var bare = await client.SolveAsync(Poses.Reach(0.5), new SolveSettings(returnGlobal: false));
            Assert.Null(bare.GlobalPositions);
        }

        [Fact]
        public async Task SolveHonoursCancellationAndTheDeadline()
        {
            using var client = await _fixture.ConnectAsync();
            using (var cancelled = new CancellationTokenSource())
            {
                cancelled.Cancel();
                await Assert.ThrowsAnyAsync<OperationCanceledException>(() => client.SolveAsync(Poses.Reach(0.5), null, cancelled.Token));
            }
            var options = _fixture.Options();
            using var hurried = await PoseClient.ConnectAsync(options);
            options.CallDeadline = TimeSpan.FromTicks(1); // read per call
            var error = await Assert.ThrowsAsync<PoseServiceException>(() => hurried.SolveAsync(Poses.Reach(0.5)));
            Assert.Equal(StatusCode.DeadlineExceeded, error.StatusCode);
        }

        [Fact]
        public async Task TheCallersHandlerOutlivesTheClientUnlessItIsOwned()
        {
            using var handler = new SocketsHttpHandler();
            var options = new PoseClientOptions { Address = _fixture.Server.Uri, HttpHandler = handler };
            using (var first = await PoseClient.ConnectAsync(options))
                await first.SolveAsync(Poses.Reach(0.2));
            // Still usable: the first client did not dispose it.
            using var second = await PoseClient.ConnectAsync(options);
            var pose = await second.SolveAsync(Poses.Reach(0.2));
            Assert.Equal(19, pose.LocalRotations.Count);
        }

        [Fact]
        public async Task TheExampleFileSolvesToTheSameFloatsAsThePythonClient()
        {
            var file = Path.Combine(RepositoryPaths.Root, "examples", "effectors.json");
            var effectors = EffectorFile.Read(file);
            Assert.Equal(6, effectors.Count);
            using var client = await _fixture.ConnectAsync();
            // Refinement off explicitly: the network's answer alone, no iteration-order effects.
            var pose = await client.SolveAsync(effectors, new SolveSettings(returnGlobal: true, refineIterations: -1));

            var script = string.Join("\n",
                "import json, sys",
                "from protores.client import PoseClient, effectors_from_json",
                "with open(sys.argv[2]) as f:",
                "    effectors = effectors_from_json(json.load(f))",
                "with PoseClient(sys.argv[1]) as client:",
                "    pose = client.solve(effectors, return_global=True, refine_iterations=-1)",
                "for a in (pose.root_position, pose.local_rotations, pose.global_positions, pose.global_rotations):",
                "    print(a.astype('<f4').tobytes().hex())");
            var lines = RunPython(script, _fixture.Server.Address, file);
            Assert.Equal(4, lines.Length);
            Assert.Equal(lines[0], Hex(new[] { pose.RootPosition.X, pose.RootPosition.Y, pose.RootPosition.Z }));
            Assert.Equal(lines[1], Hex(pose.LocalRotations.SelectMany(q => new[] { q.X, q.Y, q.Z, q.W })));
            Assert.Equal(lines[2], Hex(pose.GlobalPositions!.SelectMany(p => new[] { p.X, p.Y, p.Z })));
            Assert.Equal(lines[3], Hex(pose.GlobalRotations!.SelectMany(q => new[] { q.X, q.Y, q.Z, q.W })));
        }

        internal static string Hex(IEnumerable<float> values)
        {
            var text = new StringBuilder();
            foreach (var value in values)
            {
                var bytes = BitConverter.GetBytes(value);
                if (!BitConverter.IsLittleEndian)
                    Array.Reverse(bytes);
                text.Append(Convert.ToHexString(bytes).ToLowerInvariant());
            }
            return text.ToString();
        }

        internal static string[] RunPython(string script, params string[] arguments)
        {
            var start = new ProcessStartInfo(ProtoresServer.Python)
            {
                RedirectStandardOutput = true,
                RedirectStandardError = true,
                UseShellExecute = false,
            };
            start.ArgumentList.Add("-c");
            start.ArgumentList.Add(script);
            foreach (var argument in arguments)
                start.ArgumentList.Add(argument);
            using var process = Process.Start(start)!;
            var stderr = process.StandardError.ReadToEndAsync();
            var stdout = process.StandardOutput.ReadToEnd();
            Assert.True(process.WaitForExit(120_000), "the Python client did not finish");
            Assert.True(process.ExitCode == 0, "the Python client failed: " + stderr.Result);
            return stdout.Split('\n', StringSplitOptions.RemoveEmptyEntries | StringSplitOptions.TrimEntries);
        }

        internal static int ClosedPort()
        {
            var listener = new System.Net.Sockets.TcpListener(System.Net.IPAddress.Loopback, 0);
            listener.Start();
            var port = ((System.Net.IPEndPoint)listener.LocalEndpoint).Port;
            listener.Stop();
            return port;
        }
    }
}
