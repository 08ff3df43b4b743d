#nullable enable
namespace ProtoRes.Posing.LocalServer
{
    /// <summary>Where a <see cref="LocalServerProcess"/> is in its life.</summary>
    public enum LocalServerState
    {
        /// <summary>Started; waiting for the ready line.</summary>
        Starting,

        /// <summary>The ready line was seen; <see cref="LocalServerProcess.Address"/> is set.</summary>
        Ready,

        /// <summary>A stop was requested; waiting for the process to leave.</summary>
        Stopping,

        /// <summary>The process has exited (after a stop, or on its own).</summary>
        Exited,

        /// <summary>It never became ready: the program could not start, it exited first, or the ready timeout passed.</summary>
        Failed,
    }
}
