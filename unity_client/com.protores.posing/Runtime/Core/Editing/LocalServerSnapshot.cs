#nullable enable
using System;
using ProtoRes.Posing.LocalServer;

namespace ProtoRes.Posing.Editing
{
    /// <summary>
    /// The settings page's view of the local server, frozen at one instant (see
    /// <see cref="LayoutSnapshot{T}"/>): its process's state, ready line, failure and log tail
    /// change on the process's reader threads.
    /// </summary>
    public sealed class LocalServerSnapshot
    {
        private LocalServerSnapshot(bool running, string? startError, bool hasServer, LocalServerState state, int? processId,
            Uri? uri, string? address, string? failure, string logTail)
        {
            IsRunning = running;
            StartError = startError;
            HasServer = hasServer;
            State = state;
            ProcessId = processId;
            Uri = uri;
            Address = address;
            Failure = failure;
            LogTail = logTail;
        }

        /// <summary>Whether the host says a server runs (Start disabled, Stop enabled).</summary>
        public bool IsRunning { get; }

        /// <summary>Why the last start failed, or null.</summary>
        public string? StartError { get; }

        /// <summary>Whether there is a server process (running or ended) to show.</summary>
        public bool HasServer { get; }

        /// <summary>Its state.</summary>
        public LocalServerState State { get; }

        /// <summary>Its process id, when started.</summary>
        public int? ProcessId { get; }

        /// <summary>The address it listens on (from its ready line), or null before it.</summary>
        public Uri? Uri { get; }

        /// <summary>The ready line's address text, or null.</summary>
        public string? Address { get; }

        /// <summary>Why it failed (when <see cref="State"/> is Failed), or null.</summary>
        public string? Failure { get; }

        /// <summary>The newest log lines.</summary>
        public string LogTail { get; }

        /// <summary>Takes a snapshot of <paramref name="server"/> (null: none) with the host's running flag and start error.</summary>
        public static LocalServerSnapshot Capture(LocalServerProcess? server, bool running, string? startError, int logLines)
        {
            if (server == null)
                return new LocalServerSnapshot(running, startError, false, default, null, null, null, null, "");
            var state = server.State;
            string? failure = null;
            if (state == LocalServerState.Failed && server.Ready.Exception != null)
                failure = server.Ready.Exception.InnerException?.Message ?? server.Ready.Exception.Message;
            return new LocalServerSnapshot(running, startError, true, state, server.ProcessId, server.Uri, server.Address, failure,
                server.Log.TailText(logLines));
        }
    }
}
