using Protores.V1;

namespace ProtoRes.Posing.Client
{
    /// <summary>Settings of one <see cref="DragSession"/>.</summary>
    public sealed class DragSessionOptions
    {
        /// <summary>
        /// Options of requests sent without their own (default: <c>return_global</c> on,
        /// <c>refine_iterations</c> 0 = the server's default).
        /// </summary>
        public SolveOptions DefaultOptions { get; set; } = new SolveOptions { ReturnGlobal = true };

        /// <summary>Whether a broken stream reconnects (per the client's <see cref="PoseClientOptions.Reconnect"/>); default true.</summary>
        public bool Reconnect { get; set; } = true;
    }
}
