using System;
using System.Collections.Concurrent;
using System.Collections.Generic;
using System.Diagnostics;
using System.IO;
using System.Linq;
using System.Net.Http;
using System.Net.Sockets;
using System.Threading;
using System.Threading.Tasks;
using Grpc.Core;
using ProtoRes.Posing.Client;
using ProtoRes.Posing.Kinematics;
using Xunit;
using Xunit.Abstractions;

namespace ProtoRes.Posing.Tests.Client
{
    /// <summary><see cref="DragSession"/> over a real server's <c>SolveStream</c>.</summary>
    public class DragSessionTests : IClassFixture<PoseServerFixture>
    {
        private static readonly TimeSpan Generous = TimeSpan.FromSeconds(60);
        private readonly PoseServerFixture _fixture;
        private readonly ITestOutputHelper _output;

        public DragSessionTests(PoseServerFixture fixture, ITestOutputHelper output)
        {
            _fixture = fixture;
            _output = output;
        }

        [Fact]
        public async Task ARefinedDragSendsItsNewestAnswerAsTheCurrentPose()
        {
            // Refined, each step starts from the pose on screen: a 1.5 cm step of the hand
            // moves no other joint by more than 3 cm, and the answer differs from a solve
            // of the same step from scratch (so the current pose reached the server).
            using var client = await _fixture.ConnectAsync();
            var refined = new SolveSettings(returnGlobal: true, refineIterations: 30);
            async Task<(SolvedPose First, SolvedPose Second)> DragAsync(bool sendCurrentPose)
            {
                using var session = client.StartDrag(new DragSessionOptions
                {
                    DefaultOptions = refined,
                    SendCurrentPose = sendCurrentPose,
                });
                var first = await session.WaitForAnswerAsync(session.Send(Poses.Reach(0.0)), Generous);
                var second = await session.WaitForAnswerAsync(session.Send(Poses.Reach(0.05)), Generous);
                await session.CompleteAsync();
                return (first, second);
            }

            var (start, step) = await DragAsync(sendCurrentPose: true);
            var (_, fresh) = await DragAsync(sendCurrentPose: false);
            var hand = 7; // rHand in the CMU rig
            var reached = step.GlobalPositions![hand] - Poses.Reach(0.05)[2].Target;
            Assert.True(reached.Length() < 1e-3f, $"hand {reached.Length() * 1000:F2} mm off");
            var largest = 0f;
            for (var j = 0; j < step.GlobalPositions.Count; j++)
                if (j != hand)
                    largest = Math.Max(largest, (step.GlobalPositions[j] - start.GlobalPositions![j]).Length());
            _output.WriteLine($"largest move of another joint: {largest * 1000:F1} mm");
            Assert.True(largest < 0.03f, $"another joint moved {largest * 1000:F1} mm");
            var differs = step.LocalRotations.Zip(fresh.LocalRotations)
                .Any(p => System.Numerics.Quaternion.Dot(p.First, p.Second) < 0.99999f);
            Assert.True(differs, "the answer from the current pose equals the one from scratch");
        }

        [Fact]
        public async Task A120HzDragOfFiveSecondsKeepsTheCountersBalancedAndAnswersTheLastRequest()
        {
            using var client = await _fixture.ConnectAsync();
            using var session = client.StartDrag();
            var answeredEvents = 0;
            session.Answered += _ => Interlocked.Increment(ref answeredEvents);
            var roundTrips = new ConcurrentQueue<(ulong Sequence, TimeSpan RoundTrip)>();
            session.AnsweredWithRoundTrip += (pose, roundTrip) => roundTrips.Enqueue((pose.Sequence, roundTrip));
            const int sends = 600;
            var clock = Stopwatch.StartNew();
            ulong last = 0;
            for (var i = 0; i < sends; i++)
            {
                // Paced at 120 Hz against the wall clock; late ticks are fine (2 busy cores).
                var due = TimeSpan.FromSeconds(i / 120.0) - clock.Elapsed;
                if (due > TimeSpan.Zero)
                    await Task.Delay(due);
                var sequence = session.Send(Poses.Reach(i / (double)sends));
                Assert.Equal(last + 1, sequence);
                last = sequence;
            }
            var answer = await session.WaitForAnswerAsync(last, Generous);
            Assert.Equal(last, answer.Sequence);
            Assert.Equal(19, answer.LocalRotations.Count);
            var counters = session.Counters;
            _output.WriteLine($"120 Hz x 600 in {clock.Elapsed.TotalSeconds:F1} s: {counters}");
            Assert.Equal((ulong)sends, counters.Sent);
            Assert.True(counters.IsBalanced, counters.ToString());
            Assert.Equal(ConnectionState.Connected, session.State);
            Assert.Same(answer, session.Latest);

            await session.CompleteAsync();
            counters = session.Counters;
            Assert.True(counters.IsBalanced, counters.ToString());
            Assert.Equal(last, session.Latest!.Sequence);
            Assert.Equal(ConnectionState.Closed, session.State);
            Assert.Equal((long)counters.Answered, Volatile.Read(ref answeredEvents));
            // Every answer to a request that was written is timed; answers come in order.
            var timed = roundTrips.ToArray();
            Assert.InRange(timed.Length, 1, (int)counters.Answered);
            Assert.Equal(last, timed[^1].Sequence);
            Assert.True(timed.Zip(timed.Skip(1)).All(p => p.First.Sequence < p.Second.Sequence));
            Assert.All(timed, t => Assert.True(t.RoundTrip > TimeSpan.Zero && t.RoundTrip < Generous));
            Assert.Equal(timed[^1].RoundTrip, session.LastRoundTrip);
            var sorted = timed.Select(t => t.RoundTrip.TotalMilliseconds).OrderBy(x => x).ToArray();
            _output.WriteLine($"round trip ms: p50 {sorted[sorted.Length / 2]:F2}, p99 {sorted[(int)(sorted.Length * 0.99)]:F2}, max {sorted[^1]:F2} (2 shared cores; not a benchmark)");
            Assert.Throws<InvalidOperationException>(() => session.Send(Poses.Reach(0)));
        }

        [Fact]
        public async Task ConcurrentSendFromFourThreadsIsSafe()
        {
            using var client = await _fixture.ConnectAsync();
            using var session = client.StartDrag(new DragSessionOptions { DefaultOptions = new SolveSettings(returnGlobal: false) });
            var sequences = new ConcurrentBag<ulong>();
            var threads = Enumerable.Range(0, 4).Select(t => new Thread(() =>
            {
                for (var i = 0; i < 150; i++)
                {
                    sequences.Add(session.Send(Poses.Reach((t * 150 + i) / 600.0)));
                    if (i % 10 == 0)
                        Thread.Sleep(1);
                }
            })).ToList();
            threads.ForEach(t => t.Start());
            threads.ForEach(t => t.Join());
            Assert.Equal(Enumerable.Range(1, 600).Select(i => (ulong)i), sequences.OrderBy(s => s));
            var last = session.LastSent;
            Assert.Equal(600ul, last);
            var answer = await session.WaitForAnswerAsync(last, Generous);
            Assert.Equal(last, answer.Sequence);
            Assert.Null(answer.GlobalPositions); // the session's default options were used
            var counters = session.Counters;
            Assert.Equal(600ul, counters.Sent);
            Assert.True(counters.IsBalanced, counters.ToString());
            await session.CompleteAsync();
            Assert.True(session.Counters.IsBalanced, session.Counters.ToString());
        }

        [Fact]
        public async Task CompleteAsyncWaitsForTheAnswerToTheLastRequest()
        {
            using var client = await _fixture.ConnectAsync();
            using var session = client.StartDrag();
            for (var i = 0; i < 20; i++)
                session.Send(Poses.Reach(i / 20.0));
            await session.CompleteAsync().WaitAsync(Generous);
            Assert.Equal(20ul, session.Latest!.Sequence);
            Assert.True(session.Counters.IsBalanced, session.Counters.ToString());
            // An answer already there satisfies any earlier sequence.
            Assert.Equal(20ul, (await session.WaitForAnswerAsync(3, TimeSpan.FromSeconds(1))).Sequence);
        }

        [Fact]
        public async Task AnInvalidRequestFailsTheSessionWithTheServersMessageAndNoReconnect()
        {
            using var client = await _fixture.ConnectAsync();
            using var session = client.StartDrag();
            var faulted = new TaskCompletionSource<Exception>(TaskCreationOptions.RunContinuationsAsynchronously);
            session.Faulted += e => faulted.TrySetResult(e);
            var ok = session.Send(Poses.Reach(0.5));
            await session.WaitForAnswerAsync(ok, Generous);
            var bad = new List<PoseEffector>(Poses.Reach(0.5)) { EffectorFactory.Rotation("hip", default) };
            var sequence = session.Send(bad);
            var error = Assert.IsType<PoseServiceException>(await faulted.Task.WaitAsync(Generous));
            Assert.Equal(StatusCode.InvalidArgument, error.StatusCode);
            Assert.Contains($"request sequence {sequence}: effectors[3].rotation: zero quaternion", error.Detail);
            Assert.Equal(ConnectionState.Failed, session.State);
            Assert.Same(error, session.Failure);
            Assert.Equal(0, session.Counters.Reconnects);
            await Assert.ThrowsAsync<PoseServiceException>(() => session.WaitForAnswerAsync(sequence, TimeSpan.FromSeconds(5)));
            Assert.Throws<InvalidOperationException>(() => session.Send(Poses.Reach(0.5)));
        }

        [Fact]
        public async Task WaitingForAnAnswerThatNeverComesTimesOutAsDeadlineExceeded()
        {
            using var client = await _fixture.ConnectAsync();
            using var session = client.StartDrag();
            var error = await Assert.ThrowsAsync<PoseServiceException>(() => session.WaitForAnswerAsync(1, TimeSpan.FromMilliseconds(200)));
            Assert.Equal(StatusCode.DeadlineExceeded, error.StatusCode);
            Assert.Contains("sequence 1", error.Message);
        }

        [Fact]
        public async Task DisposingTheClientDisposesItsSessionsAndACancelledWaitIsACancellation()
        {
            var client = await _fixture.ConnectAsync();
            var session = client.StartDrag();
            await session.WaitForAnswerAsync(session.Send(Poses.Reach(0.5)), Generous);
            using (var cancel = new CancellationTokenSource())
            {
                var waiting = session.WaitForAnswerAsync(1_000, Generous, cancel.Token);
                cancel.Cancel();
                await Assert.ThrowsAnyAsync<OperationCanceledException>(() => waiting.WaitAsync(Generous));
            }
            client.Dispose();
            Assert.Equal(ConnectionState.Closed, session.State);
            Assert.Throws<ObjectDisposedException>(() => session.Send(Poses.Reach(0.5)));
            Assert.Throws<ObjectDisposedException>(() => client.StartDrag());
            await Assert.ThrowsAsync<ObjectDisposedException>(() => client.SolveAsync(Poses.Reach(0.5)));
        }

        [Fact]
        public async Task DisposeMidStreamReturnsWithinOneSecond()
        {
            using var client = await _fixture.ConnectAsync();
            var session = client.StartDrag();
            for (var i = 0; i < 50; i++)
                session.Send(Poses.Reach(i / 50.0));
            await session.WaitForAnswerAsync(1, Generous);
            var waiting = session.WaitForAnswerAsync(1_000_000, Generous);
            for (var i = 0; i < 50; i++)
                session.Send(Poses.Reach(i / 50.0));
            var clock = Stopwatch.StartNew();
            session.Dispose();
            clock.Stop();
            _output.WriteLine($"Dispose mid-stream: {clock.Elapsed.TotalMilliseconds:F0} ms");
            Assert.True(clock.Elapsed < TimeSpan.FromSeconds(1), $"Dispose took {clock.Elapsed}");
            Assert.Equal(ConnectionState.Closed, session.State);
            await Assert.ThrowsAsync<ObjectDisposedException>(() => waiting.WaitAsync(Generous));
            Assert.Throws<ObjectDisposedException>(() => session.Send(Poses.Reach(0)));
            // The client is unharmed.
            var pose = await client.SolveAsync(Poses.Reach(0.3));
            Assert.Equal(19, pose.LocalRotations.Count);
        }

        [Fact]
        public async Task AStalledConnectionHoldsAtMostOneUnsentRequestAndBoundedMemory()
        {
            using var proxy = new StallingTcpProxy(_fixture.Server.Port);
            var options = _fixture.Options(proxy.Uri);
            options.HttpHandler = new SocketsHttpHandler
            {
                // A small send buffer, so the stall bites after a few writes instead of megabytes.
                ConnectCallback = async (context, cancellationToken) =>
                {
                    var socket = new Socket(SocketType.Stream, ProtocolType.Tcp) { NoDelay = true, SendBufferSize = 4096 };
                    try
                    {
                        await socket.ConnectAsync(context.DnsEndPoint, cancellationToken);
                        return new NetworkStream(socket, ownsSocket: true);
                    }
                    catch
                    {
                        socket.Dispose();
                        throw;
                    }
                },
            };
            using var client = await PoseClient.ConnectAsync(options);
            var session = client.StartDrag();
            await session.WaitForAnswerAsync(session.Send(Poses.Reach(0)), Generous);
            proxy.Stall();
            // The most effectors a request may carry (about 2 KB on the wire), so the
            // transport's buffers fill after a few thousand writes rather than tens of thousands.
            var effectors = Enumerable.Range(0, 64)
                .Select(j => EffectorFactory.Position(client.Skeleton.JointNames[j % 19], new System.Numerics.Vector3(0.01f * j, 1f, 0.2f)))
                .ToArray();

            // Send for 100 ms at a time until the transport stops taking writes (HTTP/2 flow
            // control and socket buffers full): the writer's one pending write then does not
            // complete, so the newest request stays in the slot.
            ulong sentBeforeMeasuring = 1;
            var stallClock = Stopwatch.StartNew();
            while (true)
            {
                Assert.True(stallClock.Elapsed < Generous, "the stalled transport kept taking writes: " + session.Counters);
                var burst = Stopwatch.StartNew();
                while (burst.ElapsedMilliseconds < 100)
                {
                    session.Send(effectors);
                    sentBeforeMeasuring++;
                }
                await Task.Delay(200);
                if (session.UnsentCount == 1)
                    break;
            }
            var before = GC.GetTotalMemory(forceFullCollection: true);
            var writtenBeforeMeasuring = session.Counters.Written;
            var maxUnsent = 0;
            for (var i = 0; i < 100_000; i++)
            {
                session.Send(effectors);
                if ((i & 1023) == 0)
                    maxUnsent = Math.Max(maxUnsent, session.UnsentCount);
            }
            await Task.Delay(300);
            var after = GC.GetTotalMemory(forceFullCollection: true);
            var counters = session.Counters;
            _output.WriteLine($"the writer had taken {writtenBeforeMeasuring} requests when the stall bit; after 100k more sends: {counters}; " +
                              $"memory growth {(after - before) / 1024.0:F0} KiB; the proxy took {proxy.BytesFromClients} bytes; " +
                              $"warm-up {stallClock.Elapsed.TotalSeconds:F1} s; state {session.State}; last break: {session.LastBreak?.Message}");
            Assert.Null(session.LastBreak);
            Assert.Equal(sentBeforeMeasuring + 100_000, counters.Sent);
            Assert.True(counters.Unsent <= 1 && maxUnsent <= 1, counters.ToString());
            // Everything not written was dropped in the client: nothing else holds requests.
            Assert.Equal(counters.Sent, counters.Written + counters.Dropped + (ulong)counters.Unsent);
            // The transport took (almost) nothing more: the 100k went nowhere but the one slot.
            Assert.True(counters.Written - writtenBeforeMeasuring < 1_000, counters.ToString());
            Assert.True(after - before < 4 << 20, $"memory grew by {after - before} bytes");

            var clock = Stopwatch.StartNew();
            session.Dispose();
            Assert.True(clock.Elapsed < TimeSpan.FromSeconds(1), $"Dispose on a stalled stream took {clock.Elapsed}");
        }

        [Fact]
        public async Task HundredClientAndSessionCyclesLeaveNoThreadsOrHandlesBehind()
        {
            async Task Cycle()
            {
                using var client = await _fixture.ConnectAsync();
                using var session = client.StartDrag();
                var answer = await session.WaitForAnswerAsync(session.Send(Poses.Reach(0.4)), Generous);
                Assert.Equal(1ul, answer.Sequence);
            }

            // The thread pool keeps a few idle workers for a while, so some slack; a leak per
            // cycle would show as 100 or more.
            const int ThreadSlack = 12, HandleSlack = 16;
            for (var i = 0; i < 10; i++)
                await Cycle(); // warm-up: pools, JIT, the first connections
            var (threadsBefore, handlesBefore) = await SettledCountsAsync(int.MaxValue, int.MaxValue);
            for (var i = 0; i < 100; i++)
                await Cycle();
            var (threadsAfter, handlesAfter) = await SettledCountsAsync(threadsBefore + ThreadSlack, handlesBefore + HandleSlack);
            _output.WriteLine($"threads {threadsBefore} -> {threadsAfter}, handles {handlesBefore} -> {handlesAfter}");
            Assert.True(threadsAfter <= threadsBefore + ThreadSlack, $"threads grew {threadsBefore} -> {threadsAfter}");
            Assert.True(handlesAfter <= handlesBefore + HandleSlack, $"handles grew {handlesBefore} -> {handlesAfter}");
        }

        /// <summary>Thread and fd counts after GC, polled for up to 10 s until within the given bounds.</summary>
        private static async Task<(int Threads, int Handles)> SettledCountsAsync(int threadBound, int handleBound)
        {
            var clock = Stopwatch.StartNew();
            while (true)
            {
                GC.Collect();
                GC.WaitForPendingFinalizers();
                GC.Collect();
                await Task.Delay(250);
                int threads;
                using (var process = Process.GetCurrentProcess())
                    threads = process.Threads.Count;
                var handles = Directory.GetFiles("/proc/self/fd").Length;
                if ((threads <= threadBound && handles <= handleBound) || clock.Elapsed > TimeSpan.FromSeconds(10))
                    return (threads, handles);
            }
        }
    }
}
