#nullable enable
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

        /// <summary>
        /// Whether each request carries the newest answer of this stream as
        /// <c>current_pose</c>, so a refined drag moves the pose as little as its effectors
        /// need (coherent from step to step); default true. Nothing is sent before the
        /// stream's first answer, and a reconnect starts afresh (the model may have changed).
        /// </summary>
        public bool SendCurrentPose { get; set; } = true;

        /// <summary>Whether a broken stream reconnects (per the client's <see cref="PoseClientOptions.Reconnect"/>); default true.</summary>
        public bool Reconnect { get; set; } = true;
    }
}
