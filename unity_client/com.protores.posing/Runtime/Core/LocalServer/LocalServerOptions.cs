#nullable enable
using System;
using System.Collections.Generic;

namespace ProtoRes.Posing.LocalServer
{
    /// <summary>How to start a local <c>protores serve</c> (plain settable properties).</summary>
    public sealed class LocalServerOptions
    {
        /// <summary>The command; default <see cref="LocalServerCommand.DefaultCommandLine"/>.</summary>
        public LocalServerCommand Command { get; set; } = LocalServerCommand.Parse(LocalServerCommand.DefaultCommandLine);

        /// <summary>The working directory; null or empty = the current directory (in Unity, the project folder).</summary>
        public string? WorkingDirectory { get; set; }

        /// <summary>
        /// Variables set for the process on top of the inherited environment (a null value removes
        /// one), e.g. <c>PROTORES_TOKEN</c>, which the server reads so the token stays out of the
        /// process list. <c>PYTHONUNBUFFERED=1</c> is added unless set here, so lines arrive as printed.
        /// </summary>
        public IDictionary<string, string?> Environment { get; set; } = new Dictionary<string, string?>();

        /// <summary>How many log lines to keep (a ring; older ones are dropped).</summary>
        public int LogCapacity { get; set; } = 200;

        /// <summary>How long to wait for the ready line (loading the model can take a while on a cold disk).</summary>
        public TimeSpan ReadyTimeout { get; set; } = TimeSpan.FromSeconds(120);

        /// <summary>
        /// How long <see cref="LocalServerProcess.Stop"/> waits after the graceful request before
        /// killing; longer than the server's own default <c>--grace</c> of 5 s for calls in progress.
        /// </summary>
        public TimeSpan StopGracePeriod { get; set; } = TimeSpan.FromSeconds(8);
    }
}
