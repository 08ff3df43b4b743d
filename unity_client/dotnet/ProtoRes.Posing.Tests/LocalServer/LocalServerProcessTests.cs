using System;
using System.Collections.Generic;
using System.Linq;
using System.Net.Sockets;
using System.Runtime.InteropServices;
using System.Text.Json;
using System.Threading.Tasks;
using ProtoRes.Posing.LocalServer;
using ProtoRes.Posing.Tests.Support;
using Xunit;

namespace ProtoRes.Posing.Tests.LocalServer
{
    /// <summary>
    /// <see cref="LocalServerProcess"/> starting the REAL <c>protores serve</c> (and small Python
    /// stand-ins for the failure cases), as the settings page does.
    /// </summary>
    public class LocalServerProcessTests
    {
        private static readonly TimeSpan Generous = TimeSpan.FromSeconds(150);

        private static LocalServerOptions Python(params string[] arguments) => new LocalServerOptions
        {
            Command = new LocalServerCommand(ProtoresServer.Python, arguments),
        };

        private static async Task<T> Within<T>(Task<T> task)
        {
            var winner = await Task.WhenAny(task, Task.Delay(Generous));
            Assert.True(winner == task, "timed out");
            return await task;
        }

        private static async Task<LocalServerException> FaultOf(Task task)
        {
            var winner = await Task.WhenAny(task, Task.Delay(Generous));
            Assert.True(winner == task, "timed out");
            return await Assert.ThrowsAsync<LocalServerException>(() => task);
        }

        private static bool Answers(Uri uri)
        {
            using var client = new TcpClient();
            try
            {
                client.Connect(uri.Host, uri.Port);
                return client.Connected;
            }
            catch (SocketException)
            {
                return false;
            }
        }

        [Fact]
        public async Task StartsTheRealServerWaitsForReadyAndStopsItGracefully()
        {
            var options = Python("-m", "protores.cli", "serve", "--host", "127.0.0.1", "--port", "0", "--threads", "1");
            options.Environment["PROTORES_TOKEN"] = "local-secret";
            using var server = LocalServerProcess.Start(options);
            var states = new List<LocalServerState>();
            server.StateChanged += s => { lock (states) states.Add(s); };

            var address = await Within(server.Ready);
            Assert.Equal(LocalServerState.Ready, server.State);
            Assert.Equal(address, server.Address);
            Assert.StartsWith("127.0.0.1:", address);
            var uri = server.Uri!;
            Assert.Equal("http", uri.Scheme);
            Assert.Equal("127.0.0.1", uri.Host);
            Assert.True(uri.Port > 0);
            Assert.True(Answers(uri), "nothing accepts connections at " + uri);
            var log = server.Log.TailText(200);
            Assert.Contains(LocalServerProcess.ReadyLinePrefix + address, log);
            // The environment reached the server: it now demands the token.
            Assert.Contains("token required", log);
            Assert.NotNull(server.ProcessId);

            var graceful = await server.StopAsync();
            Assert.Equal(LocalServerState.Exited, server.State);
            Assert.True(server.Exited.IsCompleted);
            if (!RuntimeInformation.IsOSPlatform(OSPlatform.Windows))
            {
                Assert.True(graceful, "needed a kill:\n" + server.Log.TailText());
                Assert.Equal(0, server.ExitCode);
                Assert.Contains("protores serve: stopped", server.Log.TailText(200));
            }
            Assert.False(Answers(uri), "still accepting at " + uri + " after Stop");
            lock (states)
                Assert.Equal(new[] { LocalServerState.Ready, LocalServerState.Stopping, LocalServerState.Exited }, states);
            Assert.True(server.Stop(), "a second Stop is a no-op");
        }

        [Fact]
        public async Task ANonexistentProgramFaultsReadyWithItsName()
        {
            using var server = LocalServerProcess.Start(new LocalServerOptions
            {
                Command = LocalServerCommand.Parse("protores-no-such-program-7f3a serve"),
            });
            var error = await FaultOf(server.Ready);
            Assert.Contains("could not start 'protores-no-such-program-7f3a'", error.Message);
            Assert.Contains("[local server] starting: protores-no-such-program-7f3a serve", error.Message);
            Assert.Equal(LocalServerState.Failed, server.State);
            Assert.True(server.Exited.IsCompleted);
            Assert.Null(server.ProcessId);
            Assert.True(server.Stop());
        }

        [Fact]
        public async Task AProgramThatExitsAtOnceFaultsWithItsOutputAndCode()
        {
            using var server = LocalServerProcess.Start(Python("-c", "import sys; print('about to fail'); sys.exit('boom')"));
            var error = await FaultOf(server.Ready);
            Assert.Contains("exited with code 1 before it was ready", error.Message);
            Assert.Contains("about to fail", error.Message);
            Assert.Contains("boom", error.Message);
            Assert.Contains("boom", error.LogTail);
            Assert.Equal(1, error.ExitCode);
            Assert.Equal(LocalServerState.Failed, server.State);
            await Within(server.Exited.ContinueWith(_ => true));
            Assert.Equal(1, server.ExitCode);
        }

        [Fact]
        public async Task NoReadyLineWithinTheTimeoutFaultsAndKills()
        {
            var options = Python("-c", "import time; print('loading forever', flush=True); time.sleep(120)");
            options.ReadyTimeout = TimeSpan.FromSeconds(3);
            using var server = LocalServerProcess.Start(options);
            var error = await FaultOf(server.Ready);
            Assert.Contains("printed no ready line within 3 s", error.Message);
            Assert.Contains("loading forever", error.Message);
            await Within(server.Exited.ContinueWith(_ => true));
            Assert.NotEqual(0, server.ExitCode);
        }

        [Fact]
        public async Task AServerIgnoringSigtermIsKilledAfterTheGracePeriod()
        {
            var options = Python("-c",
                "import signal, time; signal.signal(signal.SIGTERM, signal.SIG_IGN); " +
                "print('protores: listening on 127.0.0.1:1', flush=True); time.sleep(120)");
            options.StopGracePeriod = TimeSpan.FromSeconds(1);
            using var server = LocalServerProcess.Start(options);
            Assert.Equal("127.0.0.1:1", await Within(server.Ready));
            Assert.False(server.Stop(), "a process ignoring SIGTERM cannot leave gracefully");
            Assert.Equal(LocalServerState.Exited, server.State);
            Assert.NotEqual(0, server.ExitCode);
            Assert.Contains("killing", server.Log.TailText());
        }

        [Fact]
        public async Task DisposeStopsTheProcess()
        {
            var server = LocalServerProcess.Start(Python("-c",
                "import time; print('protores: listening on 0.0.0.0:5', flush=True); time.sleep(120)"));
            await Within(server.Ready);
            Assert.Equal(new Uri("http://127.0.0.1:5"), server.Uri);
            server.Dispose();
            Assert.True(server.Exited.IsCompleted);
            Assert.Equal(LocalServerState.Exited, server.State);
        }

        [Fact]
        public async Task ArgumentsReachTheProgramAsSeparateArgvEntries()
        {
            var words = new[] { "a b", "it's", "\"q\"", "back\\slash\\", "", "C:\\dir\\x.pt" };
            var line = new LocalServerCommand(ProtoresServer.Python,
                new[] { "-c", "import sys, json; print('ARGV ' + json.dumps(sys.argv[1:]), flush=True)" }.Concat(words).ToArray()).ToString();
            using var server = LocalServerProcess.Start(new LocalServerOptions
            {
                Command = LocalServerCommand.Parse(line),
                Environment = { ["PROTORES_TEST_UNSET_ME"] = null },
            });
            await FaultOf(server.Ready); // it exits (code 0) without a ready line
            var argvLine = server.Log.Tail(100).Single(l => l.StartsWith("ARGV ", StringComparison.Ordinal));
            var argv = JsonSerializer.Deserialize<string[]>(argvLine.Substring(5));
            Assert.Equal(words, argv);
            Assert.Equal(0, server.ExitCode);
        }

        [Fact]
        public async Task StoppingBeforeReadyFaultsReady()
        {
            using var server = LocalServerProcess.Start(Python("-c", "import time; print('warming up', flush=True); time.sleep(120)"));
            await Task.Delay(500);
            Assert.Equal(LocalServerState.Starting, server.State);
            server.Stop();
            var error = await FaultOf(server.Ready);
            Assert.Contains("stopped before it was ready", error.Message);
            Assert.Equal(LocalServerState.Exited, server.State);
            Assert.Null(server.Address);
        }

        [Fact]
        public async Task TheLogKeepsOnlyTheNewestLines()
        {
            var options = Python("-c", "import sys\nfor i in range(1000): print('line', i)\nsys.exit(3)");
            options.LogCapacity = 50;
            using var server = LocalServerProcess.Start(options);
            var error = await FaultOf(server.Ready);
            await Within(server.Exited.ContinueWith(_ => true));
            Assert.True(server.Log.TotalLines >= 1000, "lines seen: " + server.Log.TotalLines);
            var kept = server.Log.Tail(int.MaxValue);
            Assert.Equal(50, kept.Count);
            Assert.Contains("line 999", kept);
            Assert.DoesNotContain("line 0", kept);
            Assert.Contains("line 999", error.Message);
            Assert.Equal(3, error.ExitCode);
        }

        [Fact]
        public void TheSingleStringFallbackSplitsIntoTheSameArgv()
        {
            // What a runtime without ProcessStartInfo.ArgumentList gets instead.
            var words = new[] { "plain", "a b", "", "tab\there", "q\"uote", "back\\slash", "ends\\", "\\\"", "\\\\\"x", "C:\\dir\\x.pt", "it's" };
            var command = new LocalServerCommand(ProtoresServer.Python,
                new[] { "-c", "import sys, json; print(json.dumps(sys.argv[1:]))" }.Concat(words).ToArray());
            var start = new System.Diagnostics.ProcessStartInfo(command.Program, command.ArgumentsAsProcessString())
            {
                RedirectStandardOutput = true,
                UseShellExecute = false,
            };
            using var process = System.Diagnostics.Process.Start(start)!;
            var output = process.StandardOutput.ReadToEnd();
            Assert.True(process.WaitForExit(60_000));
            Assert.Equal(words, JsonSerializer.Deserialize<string[]>(output));
        }
    }
}
