#nullable enable
using System;

namespace ProtoRes.Posing.LocalServer
{
    /// <summary>A local server that did not become ready; the message ends with the tail of its log.</summary>
    public sealed class LocalServerException : ProtoResException
    {
        /// <summary>The newest log lines at the time of the failure.</summary>
        public string LogTail { get; }

        /// <summary>The process's exit code when it had exited, else null.</summary>
        public int? ExitCode { get; }

        /// <summary>Builds the exception; the message is <paramref name="reason"/> followed by the log tail.</summary>
        public LocalServerException(string reason, string logTail, int? exitCode = null, Exception? inner = null)
            : base(logTail.Length == 0 ? reason + " (it printed nothing)" : reason + "; its log ends with:\n" + logTail, inner)
        {
            LogTail = logTail;
            ExitCode = exitCode;
        }
    }
}
