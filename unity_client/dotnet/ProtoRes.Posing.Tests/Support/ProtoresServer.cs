using System;
using System.Collections.Generic;
using System.Diagnostics;
using System.IO;
using System.Text;
using System.Threading;

namespace ProtoRes.Posing.Tests.Support
{
    /// <summary>
    /// A real <c>protores serve</c> subprocess on loopback (the Python server, shipped model).
    /// The interpreter comes from <c>PROTORES_PYTHON</c> (default <c>python3</c>); it must have
    /// the project installed. The server picks a free port (<c>--port 0</c>) unless one is
    /// given, and is ready once it prints <c>protores: listening on HOST:PORT</c>.
    /// </summary>
    public sealed class ProtoresServer : IDisposable
    {
        private static readonly TimeSpan StartTimeout = TimeSpan.FromSeconds(120);
        private readonly Process _process;
        private readonly StringBuilder _log = new StringBuilder();

        /// <summary>"127.0.0.1:PORT".</summary>
        public string Address { get; }

        /// <summary>"http://127.0.0.1:PORT" (or https with TLS).</summary>
        public Uri Uri { get; }

        /// <summary>The port the server listens on.</summary>
        public int Port { get; }

        private ProtoresServer(Process process, string address, bool tls)
        {
            _process = process;
            Address = address;
            Port = int.Parse(address.Substring(address.LastIndexOf(':') + 1));
            Uri = new Uri((tls ? "https://" : "http://") + address);
        }

        /// <summary>The Python interpreter used for the server and the Python client.</summary>
        public static string Python =>
            Environment.GetEnvironmentVariable("PROTORES_PYTHON") is { Length: > 0 } python ? python : "python3";

        /// <summary>Starts a server; extra arguments go to <c>protores serve</c>.</summary>
        public static ProtoresServer Start(int port = 0, IReadOnlyList<string>? extraArguments = null,
            IReadOnlyDictionary<string, string>? environment = null)
        {
            var start = new ProcessStartInfo(Python)
            {
                RedirectStandardOutput = true,
                RedirectStandardError = true,
                UseShellExecute = false,
            };
            foreach (var argument in new[] { "-m", "protores.cli", "serve", "--host", "127.0.0.1",
                         "--port", port.ToString(), "--threads", "1" })
                start.ArgumentList.Add(argument);
            var tls = false;
            if (extraArguments != null)
            {
                foreach (var argument in extraArguments)
                {
                    start.ArgumentList.Add(argument);
                    tls |= argument == "--tls-cert";
                }
            }
            start.Environment["PYTHONUNBUFFERED"] = "1";
            if (environment != null)
                foreach (var pair in environment)
                    start.Environment[pair.Key] = pair.Value;

            var process = Process.Start(start) ?? throw new InvalidOperationException("could not start " + Python);
            var log = new StringBuilder();
            var ready = new ManualResetEventSlim();
            string? address = null;
            process.OutputDataReceived += (_, e) =>
            {
                if (e.Data == null) return;
                lock (log) log.AppendLine(e.Data);
                const string prefix = "protores: listening on ";
                if (address == null && e.Data.StartsWith(prefix, StringComparison.Ordinal))
                {
                    address = e.Data.Substring(prefix.Length).Trim();
                    ready.Set();
                }
            };
            process.ErrorDataReceived += (_, e) =>
            {
                if (e.Data == null) return;
                lock (log) log.AppendLine(e.Data);
            };
            process.EnableRaisingEvents = true;
            process.Exited += (_, _) => ready.Set();
            process.BeginOutputReadLine();
            process.BeginErrorReadLine();
            if (!ready.Wait(StartTimeout) || address == null)
            {
                try { process.Kill(true); } catch (InvalidOperationException) { }
                string text;
                lock (log) text = log.ToString();
                throw new InvalidOperationException(
                    $"protores serve did not become ready ({Python} -m protores.cli serve):\n{text}");
            }
            var server = new ProtoresServer(process, address, tls);
            lock (log) server._log.Append(log);
            return server;
        }

        /// <summary>Kills the server at once (SIGKILL), as a crash would.</summary>
        public void Kill()
        {
            try
            {
                if (!_process.HasExited)
                    _process.Kill(true);
            }
            catch (InvalidOperationException)
            {
                // already gone
            }
            _process.WaitForExit(10_000);
        }

        /// <summary>Whether the process is still running.</summary>
        public bool IsRunning => !_process.HasExited;

        /// <summary>What the server printed before it became ready.</summary>
        public string StartupLog => _log.ToString();

        /// <inheritdoc />
        public void Dispose()
        {
            Kill();
            _process.Dispose();
        }
    }
}
