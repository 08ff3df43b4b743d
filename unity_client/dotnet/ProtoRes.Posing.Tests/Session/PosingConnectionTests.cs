// Tests of the engine-free host object (Runtime/Core/Session/PosingConnection*.cs) that the
// Unity layer drives, against the real server.
using System;
using System.Collections.Generic;
using System.Diagnostics;
using System.Net.Http;
using System.Numerics;
using System.Threading;
using System.Threading.Tasks;
using ProtoRes.Posing.Client;
using ProtoRes.Posing.Session;
using ProtoRes.Posing.Kinematics;
using ProtoRes.Posing.Retargeting;
using ProtoRes.Posing.Tests.Support;
using Xunit;

namespace ProtoRes.Posing.Tests.Session
{
    /// <summary>One real server for the class.</summary>
    public sealed class PosingConnectionServer : IDisposable
    {
        /// <summary>The server.</summary>
        public ProtoresServer Server { get; } = ProtoresServer.Start();

        /// <inheritdoc />
        public void Dispose() => Server.Dispose();
    }

    /// <summary>
    /// <see cref="PosingConnection"/> over real gRPC: connect, one-off solves, a streamed drag
    /// whose last answer is the one kept, balanced counters, errors in the status, disposal.
    /// </summary>
    public class PosingConnectionTests : IClassFixture<PosingConnectionServer>
    {
        private static readonly TimeSpan Generous = TimeSpan.FromSeconds(30);
        private readonly PosingConnectionServer _fixture;

        public PosingConnectionTests(PosingConnectionServer fixture) => _fixture = fixture;

        private async Task<PosingConnection> ConnectAsync(Uri? address = null)
        {
            var map = JointMap.CmuDefault;
            using var probe = await ProtoRes.Posing.Client.PoseClient.ConnectAsync(new ProtoRes.Posing.Client.PoseClientOptions
            {
                Address = _fixture.Server.Uri,
                HttpHandler = new SocketsHttpHandler(),
                DisposeHttpHandler = true,
            });
            var rig = SyntheticRigs.FromServerSkeleton(probe.Skeleton, map, new SyntheticRigOptions { Scale = 1.3f });
            return await PosingConnection.ConnectAsync(address ?? _fixture.Server.Uri, null, new SocketsHttpHandler(), rig, map);
        }

        // Feet held at rest, the right hand at a target: a pose the model can reach.
        private static List<PosingPin> Pins(HumanoidRig rig, Vector3 handOffset)
        {
            var rest = rig.RestWorldPositions;
            return new List<PosingPin>
            {
                PosingPin.ForPosition("LeftFoot", rest[rig.IndexOf("LeftFoot")]),
                PosingPin.ForPosition("RightFoot", rest[rig.IndexOf("RightFoot")]),
                PosingPin.ForPosition("RightHand", rest[rig.IndexOf("RightHand")] + handOffset),
            };
        }

        [Fact]
        public async Task ConnectsSolvesOnceAndHandsThePoseOverOnce()
        {
            using var connection = await ConnectAsync();
            Assert.False(string.IsNullOrEmpty(connection.ModelId));
            Assert.Equal(ConnectionState.Connected, connection.Status.State);
            Assert.True(PosingConnectionRegistry.Count >= 1);
            Assert.False(connection.TryTakePose(out _));

            Assert.True(await connection.SolveOnceAsync(Pins(connection.Rig, new Vector3(0f, 0.2f, 0.2f)), -1));
            Assert.True(connection.TryTakePose(out var pose));
            Assert.Equal(connection.Rig.BoneCount, pose.BoneCount);
            foreach (var q in pose.WorldRotations)
                Assert.InRange(q.Length(), 0.999f, 1.001f);
            Assert.False(connection.TryTakePose(out _), "a pose is handed over once");
            var status = connection.Status;
            Assert.True(status.LatencyMilliseconds > 0, "latency " + status.LatencyMilliseconds);
            Assert.Null(status.LastError);
        }

        [Fact]
        public async Task ADragKeepsTheAnswerToTheLastRequestAndBalancesItsCounters()
        {
            using var connection = await ConnectAsync();
            connection.BeginDrag();
            Assert.True(connection.IsDragging);
            ulong last = 0;
            var clock = Stopwatch.StartNew();
            for (var i = 0; i < 120; i++)
            {
                var t = i / 120f;
                last = connection.Send(Pins(connection.Rig, new Vector3(0.2f * MathF.Sin(6f * t), 0.1f + 0.2f * t, 0.15f)), -1);
                // ~120 Hz; never asserted on.
                var due = TimeSpan.FromSeconds((i + 1) / 120.0) - clock.Elapsed;
                if (due > TimeSpan.Zero)
                    await Task.Delay(due);
            }
            Assert.Equal(120ul, last);
            Assert.True(connection.EndDrag(Generous), "the last answer did not arrive: " + connection.Status.LastError);
            Assert.False(connection.IsDragging);
            Assert.True(connection.TryTakePose(out var pose));
            Assert.Equal(last, pose.Sequence);
            var status = connection.Status;
            Assert.Equal(120ul, status.Sent);
            Assert.Equal(status.Sent, status.Answered + status.Skipped + status.Dropped);
            Assert.True(status.Answered >= 1);
            Assert.Null(status.LastError);
        }

        [Fact]
        public async Task BadPinsAreRefusedBeforeSendingAndNothingIsQueued()
        {
            using var connection = await ConnectAsync();
            var pins = Pins(connection.Rig, Vector3.Zero);
            pins[0].Weight = 2f;
            Assert.Throws<ArgumentException>(() => connection.Send(pins, -1));
            Assert.Equal(0ul, connection.Send(new List<PosingPin>(), -1)); // nothing to send
            Assert.False(await connection.SolveOnceAsync(new List<PosingPin>(), -1));
        }

        [Fact]
        public async Task AnUnreachableServerShowsInTheStatusNotAsAnException()
        {
            using var connection = await ConnectAsync();
            var server = ProtoresServer.Start();
            var other = await PosingConnection.ConnectAsync(server.Uri, null, new SocketsHttpHandler(), connection.Rig, JointMap.CmuDefault);
            server.Dispose(); // killed
            try
            {
                Assert.False(await other.SolveOnceAsync(Pins(other.Rig, Vector3.Zero), -1));
                Assert.False(string.IsNullOrEmpty(other.Status.LastError));
                Assert.False(other.TryTakePose(out _));
            }
            finally
            {
                other.Dispose();
            }
        }

        [Fact]
        public async Task DisposeAllClosesOpenConnectionsMidStreamQuickly()
        {
            var connection = await ConnectAsync();
            connection.BeginDrag();
            connection.Send(Pins(connection.Rig, new Vector3(0f, 0.1f, 0.1f)), -1);
            var clock = Stopwatch.StartNew();
            var closed = PosingConnectionRegistry.DisposeAll(error => throw new Xunit.Sdk.XunitException("dispose threw: " + error));
            Assert.True(clock.Elapsed < TimeSpan.FromSeconds(5), "took " + clock.Elapsed); // contract: about 1 s; generous here
            Assert.True(closed >= 1);
            Assert.True(connection.IsDisposed);
            Assert.Equal(ConnectionState.Closed, connection.Status.State);
            Assert.Throws<ObjectDisposedException>(() => connection.BeginDrag());
            connection.Dispose(); // twice is fine
        }
    }
}
