// The per-rig connection owner (Runtime/Core/Session/PosingConnectionOwner.cs) under the churn a
// Unity editor puts it through, against the real server: channels and handshakes are counted
// on the wire (ChannelCounter), time is a fake clock where the idle policy needs it.
using System;
using System.Collections.Generic;
using System.Net.Http;
using System.Threading;
using System.Threading.Tasks;
using ProtoRes.Posing.Client;
using ProtoRes.Posing.Retargeting;
using ProtoRes.Posing.Session;
using ProtoRes.Posing.Tests.Support;
using Xunit;

namespace ProtoRes.Posing.Tests.Session
{
    /// <summary>One real server and a rig fitting its skeleton, for the class.</summary>
    public sealed class OwnerServer : IDisposable
    {
        public OwnerServer()
        {
            Server = ProtoresServer.Start();
            using var probe = PoseClient.ConnectAsync(new PoseClientOptions
            {
                Address = Server.Uri,
                HttpHandler = new SocketsHttpHandler(),
                DisposeHttpHandler = true,
            }).GetAwaiter().GetResult();
            Rig = SyntheticRigs.FromServerSkeleton(probe.Skeleton, JointMap.CmuDefault, new SyntheticRigOptions { Scale = 1.1f });
        }

        /// <summary>The server.</summary>
        public ProtoresServer Server { get; }

        /// <summary>A rig the default joint map fits.</summary>
        public HumanoidRig Rig { get; }

        /// <inheritdoc />
        public void Dispose() => Server.Dispose();
    }

    /// <summary>
    /// <see cref="PosingConnectionOwner"/>: borrowing keeps one connection across a tool's
    /// destruction and re-creation; connect/disconnect churn leaves exactly one channel; a stale
    /// attempt disposes what it made; the idle timer; the registry closes owners' attempts and
    /// bare clients.
    /// </summary>
    public class PosingConnectionOwnerTests : IClassFixture<OwnerServer>
    {
        private static readonly TimeSpan Generous = TimeSpan.FromSeconds(30);
        private readonly OwnerServer _fixture;

        public PosingConnectionOwnerTests(OwnerServer fixture) => _fixture = fixture;

        // What the rig hands its owner: a real connect over a counted handler.
        private Func<CancellationToken, Task<PosingConnection>> Connect(ChannelCounter counter) =>
            token => PosingConnection.ConnectAsync(_fixture.Server.Uri, null, counter.NewHandler(), _fixture.Rig, JointMap.CmuDefault, token);

        private static async Task<T> Within<T>(Task<T> task)
        {
            var done = await Task.WhenAny(task, Task.Delay(Generous));
            Assert.True(done == task, "timed out");
            return await task;
        }

        private static async Task Eventually(Func<bool> condition, string what)
        {
            var clock = System.Diagnostics.Stopwatch.StartNew();
            while (!condition())
            {
                Assert.True(clock.Elapsed < Generous, "never: " + what);
                await Task.Delay(20);
            }
        }

        [Fact]
        public async Task AToolDestroyedAndRecreatedBorrowsTheSameConnectionWithoutAHandshake()
        {
            var counter = new ChannelCounter();
            using var owner = new PosingConnectionOwner(Connect(counter));
            // The tool activates: borrows and connects.
            var lease = owner.Borrow();
            var first = await Within(owner.ConnectAsync());
            Assert.Equal(1, counter.Handshakes);
            // Unity destroys the tool (selection change, inspector rebuild) and makes a new one, five times.
            for (var i = 0; i < 5; i++)
            {
                lease.Dispose();
                lease = owner.Borrow();
                var again = await Within(owner.ConnectAsync());
                Assert.Same(first, again);
            }
            lease.Dispose();
            Assert.Equal(1, counter.Handshakes);
            Assert.Equal(1, counter.Opened);
            Assert.False(first.IsDisposed, "releasing a lease must not disconnect");
            Assert.Same(first, owner.Connection);
            Assert.Equal(1, owner.Attempts);
            // And it still answers.
            Assert.True(await first.SolveOnceAsync(new List<PosingPin> { PosingPin.ForPosition("LeftFoot", _fixture.Rig.RestWorldPositions[_fixture.Rig.IndexOf("LeftFoot")]) }, -1),
                first.Status.LastError);
        }

        [Fact]
        public async Task ConnectsWhileAnAttemptIsInFlightShareIt()
        {
            var counter = new ChannelCounter();
            using var owner = new PosingConnectionOwner(Connect(counter));
            var a = owner.ConnectAsync();
            var b = owner.ConnectAsync();
            Assert.True(owner.IsConnecting);
            Assert.Same(a, b);
            Assert.Same(await Within(a), await Within(b));
            Assert.Equal(1, counter.Handshakes);
            Assert.False(owner.IsConnecting);
        }

        [Fact]
        public async Task ConnectDisconnectConnectInQuickSuccessionLeavesExactlyOneOpenChannel()
        {
            var counter = new ChannelCounter();
            using var owner = new PosingConnectionOwner(Connect(counter));
            var stale = new List<Task<PosingConnection>>();
            for (var i = 0; i < 4; i++)
            {
                stale.Add(owner.ConnectAsync());
                if (i % 2 == 1)
                    await Task.Delay(5 * i); // some mid-handshake, some before it
                owner.Disconnect();
            }
            var last = await Within(owner.ConnectAsync());
            foreach (var attempt in stale)
            {
                // Cancelled, or it had connected before its Disconnect, which closed it.
                var error = await Record.ExceptionAsync(async () => Assert.True((await attempt).IsDisposed, "an earlier connection is still open"));
                Assert.True(error == null || error is OperationCanceledException, "unexpected: " + error);
            }
            Assert.True(await counter.SettlesAtAsync(1, Generous), $"open channels: {counter.Open} (opened {counter.Opened})");
            Assert.Same(last, owner.Connection);
            Assert.False(last.IsDisposed);
            Assert.Equal(5, owner.Attempts);

            owner.Disconnect();
            Assert.True(last.IsDisposed);
            Assert.True(await counter.SettlesAtAsync(0, Generous), $"open channels after disconnect: {counter.Open}");
        }

        [Fact]
        public async Task AStaleAttemptThatCompletesAfterDisconnectDisposesItsConnection()
        {
            var counter = new ChannelCounter();
            var made = new List<PosingConnection>();
            var gate = new TaskCompletionSource<bool>(TaskCreationOptions.RunContinuationsAsynchronously);
            // The handshake finishes (ignoring cancellation, as one that already got its answer
            // does) but hands its connection over only when the test opens the gate.
            using var owner = new PosingConnectionOwner(async _ =>
            {
                var connection = await PosingConnection.ConnectAsync(_fixture.Server.Uri, null, counter.NewHandler(), _fixture.Rig,
                    JointMap.CmuDefault, CancellationToken.None);
                lock (made)
                    made.Add(connection);
                await gate.Task;
                return connection;
            });
            var attempt = owner.ConnectAsync();
            await Eventually(() => { lock (made) return made.Count == 1; }, "the handshake finished");
            Assert.Equal(1, counter.Open);
            owner.Disconnect();
            gate.SetResult(true);
            await Assert.ThrowsAnyAsync<OperationCanceledException>(() => attempt);
            await Eventually(() => made[0].IsDisposed, "the stale attempt disposed its connection");
            Assert.Null(owner.Connection);
            Assert.True(await counter.SettlesAtAsync(0, Generous), $"open channels: {counter.Open}");
        }

        [Fact]
        public async Task AFailedAttemptReportsItsErrorAndTheNextConnectTriesAgain()
        {
            var calls = 0;
            var counter = new ChannelCounter();
            using var owner = new PosingConnectionOwner(token =>
            {
                if (Interlocked.Increment(ref calls) == 1)
                    throw new InvalidOperationException("the avatar is not Humanoid");
                return Connect(counter)(token);
            });
            var error = await Assert.ThrowsAsync<InvalidOperationException>(() => owner.ConnectAsync());
            Assert.Equal("the avatar is not Humanoid", error.Message);
            Assert.Equal("the avatar is not Humanoid", owner.LastError);
            Assert.False(owner.IsConnecting);
            var connection = await Within(owner.ConnectAsync());
            Assert.Null(owner.LastError);
            Assert.Same(connection, owner.Connection);
            Assert.Equal(2, owner.Attempts);
        }

        [Fact]
        public async Task TheIdleTimerClosesTheConnectionOnlyAfterTheLastLeaseHasBeenGoneThatLong()
        {
            var counter = new ChannelCounter();
            var clock = new ManualClock();
            using var owner = new PosingConnectionOwner(Connect(counter), TimeSpan.FromMinutes(5), clock);
            var lease = owner.Borrow();
            var connection = await Within(owner.ConnectAsync());
            Assert.Equal(0, clock.Waiting); // borrowed: no timer
            lease.Dispose();
            lease.Dispose(); // twice is harmless (does not release someone else's lease)
            Assert.Equal(1, clock.Waiting);
            clock.Advance(TimeSpan.FromMinutes(4));
            await Task.Delay(100);
            Assert.False(connection.IsDisposed, "closed before the idle timeout");
            // Borrowed again in time: the timer is cancelled, the connection kept.
            var second = owner.Borrow();
            var third = owner.Borrow();
            Assert.Equal(0, clock.Waiting);
            clock.Advance(TimeSpan.FromMinutes(10));
            await Task.Delay(100);
            Assert.False(connection.IsDisposed, "closed while borrowed");
            second.Dispose();
            Assert.Equal(0, clock.Waiting); // one lease is still out
            third.Dispose();
            Assert.Equal(1, clock.Waiting);
            clock.Advance(TimeSpan.FromMinutes(5));
            await Eventually(() => connection.IsDisposed, "the idle timer closed the connection");
            Assert.Null(owner.Connection);
            Assert.True(await counter.SettlesAtAsync(0, Generous), $"open channels: {counter.Open}");
            // The next borrower simply connects again.
            using (owner.Borrow())
                Assert.NotSame(connection, await Within(owner.ConnectAsync()));
            Assert.Equal(2, counter.Handshakes);
        }

        [Fact]
        public async Task AConnectionNobodyBorrowedDoesNotIdleOut()
        {
            var counter = new ChannelCounter();
            var clock = new ManualClock();
            using var owner = new PosingConnectionOwner(Connect(counter), TimeSpan.FromMinutes(5), clock);
            var connection = await Within(owner.ConnectAsync());
            clock.Advance(TimeSpan.FromHours(10));
            await Task.Delay(100);
            Assert.Equal(0, clock.Waiting);
            Assert.False(connection.IsDisposed);
            Assert.Same(connection, owner.Connection);
        }

        [Fact]
        public async Task DisposeClosesForGoodAndLeavesTheRegistry()
        {
            var counter = new ChannelCounter();
            var owner = new PosingConnectionOwner(Connect(counter));
            var connection = await Within(owner.ConnectAsync());
            owner.Dispose();
            owner.Dispose();
            Assert.True(owner.IsDisposed);
            Assert.True(connection.IsDisposed);
            // Thrown at the call, not through the task.
            Assert.IsType<ObjectDisposedException>(Record.Exception(() => { _ = owner.ConnectAsync(); }));
            Assert.Throws<ObjectDisposedException>(() => owner.Borrow());
            Assert.True(await counter.SettlesAtAsync(0, Generous), $"open channels: {counter.Open}");
        }

        [Fact]
        public async Task DisposeAllClosesOwnersAttemptsConnectionsAndBareClients()
        {
            var counter = new ChannelCounter();
            // A connected owner, an owner mid-handshake (held at a gate after it), and a bare
            // PoseClient a user's script made and never disposed.
            using var connected = new PosingConnectionOwner(Connect(counter));
            var open = await Within(connected.ConnectAsync());
            var gate = new TaskCompletionSource<bool>(TaskCreationOptions.RunContinuationsAsynchronously);
            PosingConnection? late = null;
            using var connecting = new PosingConnectionOwner(async _ =>
            {
                var connection = await PosingConnection.ConnectAsync(_fixture.Server.Uri, null, counter.NewHandler(), _fixture.Rig,
                    JointMap.CmuDefault, CancellationToken.None);
                Volatile.Write(ref late, connection);
                await gate.Task;
                return connection;
            });
            var attempt = connecting.ConnectAsync();
            await Eventually(() => Volatile.Read(ref late) != null, "the second handshake finished");
            var bare = await Within(PoseClient.ConnectAsync(new PoseClientOptions
            {
                Address = _fixture.Server.Uri,
                HttpHandler = counter.NewHandler(),
                DisposeHttpHandler = true,
            }));
            Assert.True(PoseClientRegistry.Count >= 3);
            Assert.Equal(3, counter.Open);

            var closed = PosingConnectionRegistry.DisposeAll(error => throw new Xunit.Sdk.XunitException("dispose threw: " + error));
            gate.SetResult(true);

            Assert.True(closed >= 3, "closed " + closed); // two connections (one installed, one not yet handed over) and the bare client
            Assert.True(open.IsDisposed);
            Assert.Null(connected.Connection);
            await Assert.ThrowsAnyAsync<OperationCanceledException>(() => attempt);
            await Eventually(() => late!.IsDisposed, "the cancelled attempt disposed its connection");
            Assert.Equal(0, PoseClientRegistry.Count);
            await Assert.ThrowsAsync<ObjectDisposedException>(() => bare.SolveAsync(Array.Empty<PoseEffector>()));
            Assert.True(await counter.SettlesAtAsync(0, Generous), $"open channels: {counter.Open}");
            // The owners are not disposed: a rig that survives (no domain reload) connects again on demand.
            Assert.False(connected.IsDisposed);
            Assert.NotSame(open, await Within(connected.ConnectAsync()));
        }
    }
}
