#nullable enable
using System;
using System.Diagnostics;
using System.Runtime.InteropServices;
using System.Threading;
using System.Threading.Tasks;

namespace ProtoRes.Posing.LocalServer
{
    /// <summary>
    /// A local <c>protores serve</c> started from a configured command line: captures its output
    /// into a bounded <see cref="LocalServerLog"/>, watches for the ready line
    /// (<c>protores: listening on HOST:PORT</c>), and stops it gracefully, then by force.
    /// </summary>
    /// <remarks>
    /// <para>Stopping: .NET Standard 2.1 has no API to send a signal, and <see cref="Process.Kill()"/>
    /// is SIGKILL, which gives the server no chance to finish calls in progress. On macOS and
    /// Linux <see cref="Stop"/> therefore runs <c>kill -TERM PID</c> (the server stops cleanly on
    /// SIGTERM, printing "protores serve: stopped" and exiting 0), waits
    /// <see cref="LocalServerOptions.StopGracePeriod"/>, and only then kills. On Windows there is no
    /// console-free equivalent of SIGTERM for a child process (CTRL_C_EVENT needs a shared console),
    /// so it kills at once; the server is stateless, so nothing is lost but the calls in flight.</para>
    /// <para>The signal goes to the started process only. Start the server directly (the
    /// <c>protores</c> script or <c>python -m protores.cli serve</c>), not through a shell wrapper,
    /// or the wrapper gets the signal and the server may outlive it.</para>
    /// <para>Never throws for a program that cannot start: <see cref="Ready"/> faults instead, with
    /// a <see cref="LocalServerException"/> whose message ends with the log, so a settings page has
    /// one place to show every failure.</para>
    /// </remarks>
    public sealed class LocalServerProcess : IDisposable
    {
        /// <summary>What the server prints once it accepts connections, followed by HOST:PORT.</summary>
        public const string ReadyLinePrefix = "protores: listening on ";

        // After the process exits, how long to wait for its pipes to drain before reporting the
        // exit anyway (a grandchild holding the pipe open must not keep the state stuck).
        private static readonly TimeSpan PipeDrainTimeout = TimeSpan.FromSeconds(2);

        private readonly object _gate = new object();
        private readonly TaskCompletionSource<string> _ready =
            new TaskCompletionSource<string>(TaskCreationOptions.RunContinuationsAsynchronously);
        private readonly TaskCompletionSource<bool> _finished =
            new TaskCompletionSource<bool>(TaskCreationOptions.RunContinuationsAsynchronously);
        private readonly CancellationTokenSource _readyTimeout = new CancellationTokenSource();
        private Process? _process;
        private LocalServerState _state = LocalServerState.Starting;
        private bool _stdoutClosed;
        private bool _stderrClosed;
        private bool _exited;
        private bool _finishing;
        private bool _disposed;
        private bool _killed;
        private bool _stopRequested;
        private string? _address;
        private int? _exitCode;
        private int? _processId;

        private LocalServerProcess(LocalServerOptions options)
        {
            Options = options;
            Log = new LocalServerLog(options.LogCapacity);
        }

        /// <summary>The options it was started with.</summary>
        public LocalServerOptions Options { get; }

        /// <summary>The newest lines of the server's stdout and stderr, plus this class's own notes (prefixed "[local server]").</summary>
        public LocalServerLog Log { get; }

        /// <summary>Where the process is in its life.</summary>
        public LocalServerState State
        {
            get { lock (_gate) return _state; }
        }

        /// <summary>Raised on a background thread whenever <see cref="State"/> changes.</summary>
        public event Action<LocalServerState>? StateChanged;

        /// <summary>"HOST:PORT" from the ready line, or null before it.</summary>
        public string? Address
        {
            get { lock (_gate) return _address; }
        }

        /// <summary>
        /// The address to connect to, from the ready line: <c>http://HOST:PORT</c> (https when the
        /// command passes <c>--tls-cert</c>); a wildcard bind (0.0.0.0, ::) becomes 127.0.0.1. Null before ready.
        /// </summary>
        public Uri? Uri
        {
            get
            {
                var address = Address;
                if (address == null)
                    return null;
                var colon = address.LastIndexOf(':');
                var host = address.Substring(0, colon);
                var port = address.Substring(colon + 1);
                if (host == "0.0.0.0" || host == "[::]" || host == "::" || host.Length == 0)
                    host = "127.0.0.1";
                var tls = false;
                foreach (var argument in Options.Command.Arguments)
                    tls |= argument == "--tls-cert" || argument.StartsWith("--tls-cert=", StringComparison.Ordinal);
                return new Uri((tls ? "https://" : "http://") + host + ":" + port);
            }
        }

        /// <summary>
        /// Completes with <see cref="Address"/> once the ready line is seen; faults with a
        /// <see cref="LocalServerException"/> (message ends with the log) when the program cannot
        /// start, exits first, is stopped first, or <see cref="LocalServerOptions.ReadyTimeout"/> passes
        /// (the process is then killed).
        /// </summary>
        public Task<string> Ready => _ready.Task;

        /// <summary>Completes once the process has exited and its output is read (at once when it never started).</summary>
        public Task Exited => _finished.Task;

        /// <summary>The operating system's process id, or null when the program never started.</summary>
        public int? ProcessId
        {
            get { lock (_gate) return _processId; }
        }

        /// <summary>The exit code once the process has exited, else null.</summary>
        public int? ExitCode
        {
            get { lock (_gate) return _exitCode; }
        }

        /// <summary>Starts the command; never throws for a bad program (see <see cref="Ready"/>).</summary>
        public static LocalServerProcess Start(LocalServerOptions? options = null)
        {
            var server = new LocalServerProcess(options ?? new LocalServerOptions());
            server.Launch();
            return server;
        }

        private void Launch()
        {
            var command = Options.Command;
            var start = new ProcessStartInfo(command.Program)
            {
                UseShellExecute = false,
                RedirectStandardOutput = true,
                RedirectStandardError = true,
                RedirectStandardInput = false,
                CreateNoWindow = true,
            };
            // ArgumentList where the runtime has it, else one string split by the same rules (U2:
            // Unity's ".NET Framework" API level may lack ArgumentList).
            if (!ProcessArguments.Apply(start, command.Arguments))
                Note("this runtime has no ProcessStartInfo.ArgumentList: passing the arguments as one string");
            if (!string.IsNullOrEmpty(Options.WorkingDirectory))
                start.WorkingDirectory = Options.WorkingDirectory;
            if (!Options.Environment.ContainsKey("PYTHONUNBUFFERED"))
                start.Environment["PYTHONUNBUFFERED"] = "1";
            foreach (var pair in Options.Environment)
            {
                if (pair.Value == null)
                    start.Environment.Remove(pair.Key);
                else
                    start.Environment[pair.Key] = pair.Value;
            }

            var process = new Process { StartInfo = start, EnableRaisingEvents = true };
            process.OutputDataReceived += (_, e) => OnLine(e.Data, isStdout: true);
            process.ErrorDataReceived += (_, e) => OnLine(e.Data, isStdout: false);
            process.Exited += (_, _) => OnExited();
            Note("starting: " + command);
            try
            {
                process.Start();
            }
            catch (Exception error) when (error is System.ComponentModel.Win32Exception || error is InvalidOperationException
                                          || error is System.IO.IOException || error is PlatformNotSupportedException)
            {
                process.Dispose();
                Note($"could not start '{command.Program}': {error.Message}");
                lock (_gate)
                {
                    _exited = _stdoutClosed = _stderrClosed = _finishing = true;
                }
                Fail($"could not start '{command.Program}' ({error.Message}); is it installed and on PATH, or give its full path",
                    null, error);
                _finished.TrySetResult(true);
                return;
            }
            lock (_gate)
            {
                _process = process;
                _processId = process.Id;
            }
            process.BeginOutputReadLine();
            process.BeginErrorReadLine();
            Task.Delay(Options.ReadyTimeout, _readyTimeout.Token).ContinueWith(t =>
            {
                if (t.IsCanceled)
                    return;
                if (Fail($"'{command}' printed no ready line within {Options.ReadyTimeout.TotalSeconds:0.#} s; it was killed", null, null))
                    KillNow();
            }, TaskScheduler.Default);
        }

        private void OnLine(string? line, bool isStdout)
        {
            if (line == null)
            {
                lock (_gate)
                {
                    if (isStdout) _stdoutClosed = true;
                    else _stderrClosed = true;
                }
                MaybeFinish();
                return;
            }
            Log.Add(line);
            if (!isStdout || !line.StartsWith(ReadyLinePrefix, StringComparison.Ordinal))
                return;
            var address = line.Substring(ReadyLinePrefix.Length).Trim();
            lock (_gate)
            {
                if (_address != null || _state != LocalServerState.Starting || address.LastIndexOf(':') <= 0)
                    return;
                _address = address;
            }
            CancelReadyTimeout();
            SetState(LocalServerState.Ready);
            _ready.TrySetResult(address);
        }

        private void OnExited()
        {
            lock (_gate)
                _exited = true;
            MaybeFinish();
            // Pipes normally close with the process; if something else holds them, report anyway.
            Task.Delay(PipeDrainTimeout).ContinueWith(_ => Finish(), TaskScheduler.Default);
        }

        private void MaybeFinish()
        {
            bool done;
            lock (_gate)
                done = _exited && _stdoutClosed && _stderrClosed;
            if (done)
                Finish();
        }

        private void Finish()
        {
            Process? process;
            lock (_gate)
            {
                // Reached from the pipes closing and from the drain timeout: report once.
                if (_finishing)
                    return;
                _finishing = true;
                process = _process;
            }
            int? code = null;
            try
            {
                if (process != null)
                    code = process.ExitCode;
            }
            catch (InvalidOperationException)
            {
                // disposed or not yet reaped: leave the code unknown
            }
            lock (_gate)
                _exitCode = code;
            Note(code.HasValue ? $"exited with code {code.Value}" : "exited");
            CancelReadyTimeout();
            if (!Fail(code.HasValue ? $"the server exited with code {code.Value} before it was ready" : "the server exited before it was ready",
                    code, null))
                SetState(LocalServerState.Exited);
            _finished.TrySetResult(true);
        }

        // Faults Ready and moves to Failed, unless Ready already completed; says whether it did.
        private bool Fail(string reason, int? exitCode, Exception? inner)
        {
            lock (_gate)
            {
                if (_ready.Task.IsCompleted)
                    return false;
            }
            var error = new LocalServerException(reason, Log.TailText(), exitCode, inner);
            if (!_ready.TrySetException(error))
                return false;
            // Nobody may be awaiting Ready (the settings page polls State): observe it so the
            // fault is not reported again as an unobserved task exception.
            _ = _ready.Task.Exception;
            SetState(LocalServerState.Failed);
            return true;
        }

        private void SetState(LocalServerState state)
        {
            lock (_gate)
            {
                if (_state == state)
                    return;
                _state = state;
            }
            StateChanged?.Invoke(state);
        }

        private void CancelReadyTimeout()
        {
            try
            {
                _readyTimeout.Cancel();
            }
            catch (ObjectDisposedException)
            {
                // disposed: the timeout is moot
            }
        }

        private void Note(string text) => Log.Add("[local server] " + text);

        /// <summary>
        /// Stops the server: a graceful request (SIGTERM via <c>kill -TERM</c> on macOS/Linux; none on
        /// Windows), up to <see cref="LocalServerOptions.StopGracePeriod"/> to leave, then a kill.
        /// Blocks until the process is gone (or 5 s after the kill). Returns true when it left
        /// without being killed (or had already exited). Safe to call more than once.
        /// </summary>
        public bool Stop() => StopCore(Options.StopGracePeriod, TimeSpan.FromSeconds(5), PipeDrainTimeout + TimeSpan.FromSeconds(1));

        /// <summary>
        /// Stops the server blocking the caller at most about <paramref name="cap"/> (plus a few
        /// tens of milliseconds to start <c>kill</c> and deliver the kill): the graceful request,
        /// up to <paramref name="cap"/> to leave, then a kill, whose exit it does not wait for. For
        /// a main thread that must not hang (before a domain reload, on quit), when no calls are in
        /// flight (the editor closes its channels first), so a server that is slow to leave loses
        /// nothing by being killed. Returns true when it left without being killed (or had already exited).
        /// </summary>
        public bool StopWithin(TimeSpan cap) =>
            StopCore(cap < TimeSpan.Zero ? TimeSpan.Zero : cap, TimeSpan.FromMilliseconds(50), TimeSpan.FromMilliseconds(50));

        // The graceful request and `grace` to leave (the `kill` helper's own run included), then a kill
        // and up to `afterKill` for the exit, then up to `drain` for the exit to be reported.
        private bool StopCore(TimeSpan grace, TimeSpan afterKill, TimeSpan drain)
        {
            Process? process;
            lock (_gate)
            {
                process = _process;
                if (process == null || _exited)
                    return true;
                _stopRequested = true;
            }
            if (State == LocalServerState.Starting)
                Fail("it was stopped before it was ready", null, null);
            else
                SetState(LocalServerState.Stopping);
            CancelReadyTimeout();

            var clock = Stopwatch.StartNew();
            var graceful = false;
            if (!RuntimeInformation.IsOSPlatform(OSPlatform.Windows) && RequestTermination(process, grace))
                graceful = WaitForExit(process, grace - clock.Elapsed);
            if (!graceful)
            {
                Note(RuntimeInformation.IsOSPlatform(OSPlatform.Windows)
                    ? "killing (Windows has no graceful stop for a console child)"
                    : $"still running {grace.TotalSeconds:0.#} s after SIGTERM: killing");
                KillNow();
                WaitForExit(process, afterKill);
            }
            // Let the exit be reported (pipes drained, state Exited) before returning.
            _finished.Task.Wait(drain);
            return graceful;
        }

        /// <summary><see cref="Stop"/> on a pool thread, so a UI thread is never blocked.</summary>
        public Task<bool> StopAsync() => Task.Run(Stop);

        // Runs `kill -TERM PID`, waiting at most `wait` for it (it takes milliseconds).
        private bool RequestTermination(Process process, TimeSpan wait)
        {
            int pid;
            try
            {
                pid = process.Id;
            }
            catch (InvalidOperationException)
            {
                return false;
            }
            try
            {
                // Two plain words: one Arguments string, no ArgumentList needed on any runtime (U2).
                var start = new ProcessStartInfo("kill", "-TERM " + pid.ToString(System.Globalization.CultureInfo.InvariantCulture))
                {
                    UseShellExecute = false,
                    CreateNoWindow = true,
                    RedirectStandardOutput = true,
                    RedirectStandardError = true,
                };
                using var kill = Process.Start(start);
                if (kill == null)
                    return false;
                if (!WaitForExit(kill, wait))
                    return false;
                Note("sent SIGTERM");
                return kill.ExitCode == 0;
            }
            catch (Exception error) when (error is System.ComponentModel.Win32Exception || error is InvalidOperationException)
            {
                Note("could not run 'kill -TERM': " + error.Message);
                return false;
            }
        }

        private static bool WaitForExit(Process process, TimeSpan timeout)
        {
            try
            {
                return process.WaitForExit((int)Math.Min(int.MaxValue, Math.Max(0, timeout.TotalMilliseconds)));
            }
            catch (InvalidOperationException)
            {
                return true;
            }
        }

        private void KillNow()
        {
            Process? process;
            lock (_gate)
            {
                process = _process;
                _killed = true;
            }
            try
            {
                if (process != null && !process.HasExited)
                    process.Kill();
            }
            catch (InvalidOperationException)
            {
                // already gone
            }
            catch (System.ComponentModel.Win32Exception)
            {
                // exiting while we asked
            }
        }

        /// <summary>
        /// Stops the server (see <see cref="Stop"/>; not again once a stop or a kill was already
        /// asked for, e.g. by <see cref="StopWithin"/>) and releases the process handle.
        /// </summary>
        public void Dispose()
        {
            bool stopped;
            lock (_gate)
            {
                if (_disposed)
                    return;
                _disposed = true;
                stopped = _killed || _stopRequested;
            }
            if (!stopped)
                Stop();
            Process? process;
            lock (_gate)
                process = _process;
            process?.Dispose();
            _readyTimeout.Dispose();
        }
    }
}
