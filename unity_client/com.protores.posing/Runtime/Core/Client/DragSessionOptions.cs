#nullable enable

namespace ProtoRes.Posing.Client
{
    /// <summary>Settings of one <see cref="DragSession"/>.</summary>
    public sealed class DragSessionOptions
    {
        /// <summary>
        /// Settings of requests sent without their own (default: <see cref="SolveSettings.Default"/>,
        /// world positions on and the server's default refinement).
        /// </summary>
        public SolveSettings DefaultOptions { get; set; } = SolveSettings.Default;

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
