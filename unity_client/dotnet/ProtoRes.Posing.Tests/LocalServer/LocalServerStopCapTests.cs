using System;
using System.Diagnostics;
using System.Runtime.InteropServices;
using System.Threading.Tasks;
using ProtoRes.Posing.LocalServer;
using ProtoRes.Posing.Tests.Support;
using Xunit;

namespace ProtoRes.Posing.Tests.LocalServer
{
    /// <summary>
    /// R11: the stop before a domain reload or quit (<see cref="LocalServerProcess.StopWithin"/>)
    /// blocks the main thread no longer than its cap, where <see cref="LocalServerProcess.Stop"/>
    /// waits the whole grace period.
    /// </summary>
    public class LocalServerStopCapTests
    {
        private static readonly TimeSpan Generous = TimeSpan.FromSeconds(60);

        // What a kill and the `kill -TERM` helper may add to the cap on a loaded machine.
        private static readonly TimeSpan Slack = TimeSpan.FromMilliseconds(700);

        private static LocalServerProcess StartStandIn(string python, TimeSpan grace)
        {
            var options = new LocalServerOptions
            {
                Command = new LocalServerCommand(ProtoresServer.Python, new[] { "-c", python }),
                StopGracePeriod = grace,
            };
            return LocalServerProcess.Start(options);
        }

        private static async Task Ready(LocalServerProcess server)
        {
            var winner = await Task.WhenAny(server.Ready, Task.Delay(Generous));
            Assert.True(winner == server.Ready, "never ready:\n" + server.Log.TailText());
            await server.Ready;
        }

        [Fact]
        public async Task AServerIgnoringSigtermIsKilledAtTheCapNotAfterTheGracePeriod()
        {
            using var server = StartStandIn(
                "import signal, time; signal.signal(signal.SIGTERM, signal.SIG_IGN); " +
                "print('protores: listening on 127.0.0.1:1', flush=True); time.sleep(120)",
                grace: TimeSpan.FromSeconds(30));
            await Ready(server);
            var cap = TimeSpan.FromMilliseconds(500);
            var clock = Stopwatch.StartNew();
            var graceful = server.StopWithin(cap);
            var took = clock.Elapsed;
            Assert.True(took < cap + Slack, $"StopWithin({cap.TotalMilliseconds} ms) blocked {took.TotalMilliseconds:0} ms");
            Assert.False(graceful, "it ignores SIGTERM, so it was killed");
            var exited = await Task.WhenAny(server.Exited, Task.Delay(Generous));
            Assert.True(exited == server.Exited, "the killed process did not exit");
            Assert.NotEqual(0, server.ExitCode);
            Assert.Contains("killing", server.Log.TailText());
            // Disposing afterwards only releases the handle: no second stop, no second wait.
            clock.Restart();
            server.Dispose();
            Assert.True(clock.Elapsed < TimeSpan.FromMilliseconds(500), "Dispose took " + clock.Elapsed);
        }

        [Fact]
        public async Task AServerThatLeavesOnSigtermLeavesGracefullyWellWithinTheCap()
        {
            if (RuntimeInformation.IsOSPlatform(OSPlatform.Windows))
                return; // Windows has no graceful stop: StopWithin kills at once there.
            using var server = StartStandIn(
                "import time; print('protores: listening on 127.0.0.1:1', flush=True); time.sleep(120)",
                grace: TimeSpan.FromSeconds(30));
            await Ready(server);
            var cap = TimeSpan.FromSeconds(5);
            var clock = Stopwatch.StartNew();
            Assert.True(server.StopWithin(cap), "needed a kill:\n" + server.Log.TailText());
            Assert.True(clock.Elapsed < cap, "took " + clock.Elapsed);
            Assert.DoesNotContain("killing", server.Log.TailText());
        }

        [Fact]
        public async Task AZeroCapKillsAtOnce()
        {
            using var server = StartStandIn(
                "import signal, time; signal.signal(signal.SIGTERM, signal.SIG_IGN); " +
                "print('protores: listening on 127.0.0.1:1', flush=True); time.sleep(120)",
                grace: TimeSpan.FromSeconds(30));
            await Ready(server);
            var clock = Stopwatch.StartNew();
            Assert.False(server.StopWithin(TimeSpan.Zero));
            Assert.True(clock.Elapsed < Slack, "took " + clock.Elapsed);
            var exited = await Task.WhenAny(server.Exited, Task.Delay(Generous));
            Assert.True(exited == server.Exited, "the killed process did not exit");
        }
    }
}
