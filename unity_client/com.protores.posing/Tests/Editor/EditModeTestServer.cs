#nullable enable
using System;
using System.Collections.Generic;
using System.Threading.Tasks;
using NUnit.Framework;
using ProtoRes.Posing.Editor;
using ProtoRes.Posing.LocalServer;

namespace ProtoRes.Posing.Tests
{
    /// <summary>
    /// The local <c>protores serve</c> the edit-mode tests talk to, started once and stopped by
    /// the fixture's one-time teardown. The command is <c>PROTORES_TEST_SERVER</c> (a command line,
    /// quoted as in Project Settings › ProtoRes Posing, e.g.
    /// <c>/path/to/venv/bin/python -m protores.cli serve --host 127.0.0.1 --port 0 --threads 1</c>);
    /// without it, the Project Settings' local-server command with <c>--port 0</c> appended (a free
    /// port, so a server the user runs on the usual port is not disturbed). Not the editor's own
    /// <see cref="LocalServerHost"/>, which the tests must not stop or restart.
    /// </summary>
    internal static class EditModeTestServer
    {
        /// <summary>The environment variable naming the server's command line.</summary>
        public const string CommandVariable = "PROTORES_TEST_SERVER";

        private static LocalServerProcess? _server;
        private static bool _fromEnvironment;

        /// <summary>Starts the server if it is not running; completes with its address once it is ready.</summary>
        public static Task<string> StartOnce()
        {
            if (_server != null && _server.State != LocalServerState.Exited && _server.State != LocalServerState.Failed)
                return _server.Ready;
            var commandLine = Environment.GetEnvironmentVariable(CommandVariable);
            _fromEnvironment = !string.IsNullOrWhiteSpace(commandLine);
            LocalServerCommand command;
            try
            {
                if (_fromEnvironment)
                {
                    command = LocalServerCommand.Parse(commandLine!);
                }
                else
                {
                    var configured = LocalServerCommand.Parse(ProtoResPosingSettings.instance.LocalServerCommandLine);
                    // argparse keeps the last --port: a free one.
                    var arguments = new List<string>(configured.Arguments) { "--port", "0" };
                    command = new LocalServerCommand(configured.Program, arguments);
                }
            }
            catch (FormatException error)
            {
                return Task.FromException<string>(error);
            }
            var settings = ProtoResPosingSettings.instance;
            _server = LocalServerProcess.Start(new LocalServerOptions
            {
                Command = command,
                WorkingDirectory = string.IsNullOrEmpty(settings.LocalServerWorkingDirectory) ? null : settings.LocalServerWorkingDirectory,
                // No token: the tests connect without one (null removes an inherited variable).
                Environment = new Dictionary<string, string?> { ["PROTORES_TOKEN"] = null },
            });
            return _server.Ready;
        }

        /// <summary>
        /// After <see cref="StartOnce"/>'s task completed: the server's address; fails the test
        /// when <c>PROTORES_TEST_SERVER</c> was set and the server did not start, ignores it (with
        /// the reason) when only the settings' command was tried.
        /// </summary>
        public static Uri AddressOrIgnore(Task<string> ready)
        {
            if (ready.Status == TaskStatus.RanToCompletion && _server?.Uri != null)
                return _server.Uri;
            var why = ready.Exception?.GetBaseException().Message ?? "it did not become ready";
            if (_fromEnvironment)
                Assert.Fail($"the test server ({CommandVariable}) did not start: {why}");
            Assert.Ignore($"No ProtoRes server for the edit-mode tests: set {CommandVariable} to a command line that starts " +
                          "`protores serve` (e.g. \"/path/to/python -m protores.cli serve --port 0\"), or fix the local-server " +
                          $"command in Project Settings › ProtoRes Posing. Tried the settings' command; it said: {why}");
            throw new InvalidOperationException("unreachable: Assert.Ignore throws");
        }

        /// <summary>Stops the server (at most a few seconds) and forgets it.</summary>
        public static void Stop()
        {
            var server = _server;
            _server = null;
            if (server == null)
                return;
            server.StopWithin(TimeSpan.FromSeconds(5));
            server.Dispose();
        }
    }
}
