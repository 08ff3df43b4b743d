#nullable enable
namespace ProtoRes.Posing.Client
{
    /// <summary>Where a <see cref="DragSession"/> stands with its server.</summary>
    public enum ConnectionState
    {
        /// <summary>The stream is open but the server has not answered on it yet.</summary>
        Connecting,

        /// <summary>The server answered on this stream, or passed the handshake after a reconnect.</summary>
        Connected,

        /// <summary>The stream broke; waiting out the backoff or repeating the handshake.</summary>
        Reconnecting,

        /// <summary>Completed or disposed; no more requests go out.</summary>
        Closed,

        /// <summary>Ended by an error that reconnecting cannot fix (see <see cref="DragSession.Failure"/>).</summary>
        Failed,
    }
}
