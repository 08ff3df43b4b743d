using System;
using System.Collections.Concurrent;
using System.Diagnostics;
using System.IO;
using System.Linq;
using System.Net.Http;
using System.Threading;
using System.Threading.Tasks;
using Grpc.Core;
using ProtoRes.Posing.Client;
using ProtoRes.Posing.Tests.Support;
using Protores.V1;
using Xunit;
using Xunit.Abstractions;

namespace ProtoRes.Posing.Tests.Client
{
    /// <summary>Backoff and reconnecting after the server dies (each test owns its server, since it kills it).</summary>
    public class ReconnectTests
    {
        private static readonly TimeSpan Generous = TimeSpan.FromSeconds(90);
        private readonly ITestOutputHelper _output;

        public ReconnectTests(ITestOutputHelper output)
        {
            _output = output;
        }

        [Fact]
        public void TheBackoffScheduleDoublesFromTheInitialDelayUpToTheCap()
        {
            var policy = new ReconnectPolicy
            {
                InitialDelay = TimeSpan.FromSeconds(0.1),
                Multiplier = 2,
                MaxDelay = TimeSpan.FromSeconds(1),
            };
            var schedule = Enumerable.Range(0, 7).Select(a => Math.Round(policy.DelayBefore(a).TotalSeconds, 6));
            Assert.Equal(new[] { 0.1, 0.2, 0.4, 0.8, 1.0, 1.0, 1.0 }, schedule);
            Assert.Equal(policy.MaxDelay, policy.DelayBefore(10_000)); // no overflow on long outages
            // Jitter stays inside its band.
            policy.Jitter = 0.25;
            var random = new Random(7);
            for (var a = 0; a < 6; a++)
            {
                var plain = policy.DelayBefore(a).TotalSeconds;
                Assert.InRange(policy.DelayBefore(a, random).TotalSeconds, 0.75 * plain - 1e-9, 1.25 * plain + 1e-9);
            }
            Assert.Throws<ArgumentException>(() => new ReconnectPolicy { Multiplier = 0.5 }.Validate());
            Assert.Throws<ArgumentException>(() => new ReconnectPolicy { MaxDelay = TimeSpan.FromMilliseconds(1) }.Validate());
        }

        [Fact]
        public async Task ASessionWhoseServerDiedBacksOffOnTheInjectedClockAndGivesUpAfterMaxAttempts()
        {
            using var server = ProtoresServer.Start();
            var clock = new RecordingClock();
            var options = new PoseClientOptions
            {
                Address = server.Uri,
                HttpHandler = new SocketsHttpHandler(),
                DisposeHttpHandler = true,
                Clock = clock,
                Reconnect = new ReconnectPolicy
                {
                    InitialDelay = TimeSpan.FromSeconds(0.1),
                    Multiplier = 2,
                    MaxDelay = TimeSpan.FromSeconds(1),
                    MaxAttempts = 6,
                },
            };
            using var client = await PoseClient.ConnectAsync(options);
            using var session = client.StartDrag();
            var faulted = new TaskCompletionSource<Exception>(TaskCreationOptions.RunContinuationsAsynchronously);
            var states = new ConcurrentQueue<ConnectionState>();
            session.Faulted += e => faulted.TrySetResult(e);
            session.StateChanged += s => states.Enqueue(s);
            await session.WaitForAnswerAsync(session.Send(Poses.Reach(0.5)), Generous);
            server.Kill();

            var error = Assert.IsType<PoseServiceException>(await faulted.Task.WaitAsync(Generous));
            _output.WriteLine("gave up with: " + error.Message);
            Assert.Equal(StatusCode.Unavailable, error.StatusCode);
            Assert.Contains("after 6 attempt(s)", error.Message);
            Assert.Equal(new[] { 0.1, 0.2, 0.4, 0.8, 1.0, 1.0 }, clock.Delays.Select(d => Math.Round(d.TotalSeconds, 6)));
            Assert.Equal(ConnectionState.Failed, session.State);
            Assert.Contains(ConnectionState.Reconnecting, states);
            Assert.Equal(0, session.Counters.Reconnects);
        }

        [Fact]
        public async Task KillingTheServerMidDragAndRestartingItOnTheSamePortDeliversTheNewestRequest()
        {
            var server = ProtoresServer.Start();
            try
            {
                var port = server.Port;
                var options = new PoseClientOptions
                {
                    Address = server.Uri,
                    HttpHandler = new SocketsHttpHandler(),
                    DisposeHttpHandler = true,
                    CallDeadline = TimeSpan.FromSeconds(10),
                    Reconnect = new ReconnectPolicy { InitialDelay = TimeSpan.FromSeconds(0.05), MaxDelay = TimeSpan.FromSeconds(0.5) },
                };
                using var client = await PoseClient.ConnectAsync(options);
                var modelId = client.Info.ModelId;
                var modelChanged = 0;
                client.ModelChanged += _ => Interlocked.Increment(ref modelChanged);
                using var session = client.StartDrag();
                var states = new ConcurrentQueue<ConnectionState>();
                session.StateChanged += s => states.Enqueue(s);

                // Drag at ~60 Hz; kill the server in the middle of it.
                var i = 0;
                async Task DragForAsync(TimeSpan duration)
                {
                    var clock = Stopwatch.StartNew();
                    while (clock.Elapsed < duration)
                    {
                        session.Send(Poses.Reach((i++ % 100) / 100.0));
                        await Task.Delay(16);
                    }
                }

                await DragForAsync(TimeSpan.FromSeconds(1));
                await session.WaitForAnswerAsync(session.LastSent, Generous);
                server.Kill();
                await DragForAsync(TimeSpan.FromSeconds(1)); // sent while the server is down
                var newestWhileDown = session.LastSent;
                Assert.NotEqual(ConnectionState.Connected, session.State);
                _output.WriteLine("the kill broke the stream with: " + session.LastBreak?.Message);
                Assert.NotNull(session.LastBreak);

                server.Dispose();
                server = StartOnPort(port);
                var answer = await session.WaitForAnswerAsync(newestWhileDown, Generous);
                Assert.Equal(newestWhileDown, answer.Sequence);
                Assert.Equal(ConnectionState.Connected, session.State);
                Assert.True(session.Counters.Reconnects >= 1, session.Counters.ToString());
                Assert.Contains(ConnectionState.Reconnecting, states);
                Assert.Equal(modelId, client.Info.ModelId); // the same model came back
                Assert.Equal(0, Volatile.Read(ref modelChanged));

                // And the drag goes on on the new stream.
                await DragForAsync(TimeSpan.FromSeconds(0.5));
                var last = session.LastSent;
                Assert.Equal(last, (await session.WaitForAnswerAsync(last, Generous)).Sequence);
                await session.CompleteAsync().WaitAsync(Generous);
                var counters = session.Counters;
                _output.WriteLine(counters.ToString());
                Assert.True(counters.IsBalanced, counters.ToString());
            }
            finally
            {
                server.Dispose();
            }
        }

        [Fact]
        public async Task AReconnectThatFindsAnotherModelReReadsTheSkeletonAndSaysSo()
        {
            // The shipped weights under another name: another model_id ("<name>-<hash>").
            var directory = Path.Combine(Path.GetTempPath(), "protores-model-" + Guid.NewGuid().ToString("N"));
            Directory.CreateDirectory(directory);
            var models = Path.Combine(RepositoryPaths.Root, "server", "protores", "models");
            File.Copy(Path.Combine(models, "default.pt"), Path.Combine(directory, "renamed.pt"));
            File.Copy(Path.Combine(models, "default.json"), Path.Combine(directory, "renamed.json"));
            var server = ProtoresServer.Start();
            try
            {
                var options = new PoseClientOptions
                {
                    Address = server.Uri,
                    HttpHandler = new SocketsHttpHandler(),
                    DisposeHttpHandler = true,
                    CallDeadline = TimeSpan.FromSeconds(10),
                    Reconnect = new ReconnectPolicy { InitialDelay = TimeSpan.FromSeconds(0.05), MaxDelay = TimeSpan.FromSeconds(0.5) },
                };
                using var client = await PoseClient.ConnectAsync(options);
                var oldSkeleton = client.Skeleton;
                Assert.StartsWith("default-", client.Info.ModelId);
                var changed = new TaskCompletionSource<PoseServerInfo>(TaskCreationOptions.RunContinuationsAsynchronously);
                client.ModelChanged += info => changed.TrySetResult(info);
                using var session = client.StartDrag();
                await session.WaitForAnswerAsync(session.Send(Poses.Reach(0.5)), Generous);

                server.Kill();
                var port = server.Port;
                server.Dispose();
                server = StartOnPort(port, "--checkpoint", Path.Combine(directory, "renamed.pt"));
                var info = await changed.Task.WaitAsync(Generous);
                Assert.StartsWith("renamed-", info.ModelId);
                Assert.Same(info, client.Info);
                Assert.NotSame(oldSkeleton, client.Skeleton); // read again
                Assert.Equal(oldSkeleton.JointNames, client.Skeleton.JointNames);
                var sequence = session.Send(Poses.Reach(0.6));
                var answer = await session.WaitForAnswerAsync(sequence, Generous);
                Assert.Equal(info.ModelId, answer.ModelId);
            }
            finally
            {
                server.Dispose();
                Directory.Delete(directory, true);
            }
        }

        /// <summary>The port was just freed by a killed server; retry briefly if the OS still holds it.</summary>
        private static ProtoresServer StartOnPort(int port, params string[] arguments)
        {
            for (var attempt = 0; ; attempt++)
            {
                try
                {
                    return ProtoresServer.Start(port, arguments);
                }
                catch (InvalidOperationException) when (attempt < 5)
                {
                    Thread.Sleep(1000);
                }
            }
        }
    }
}
