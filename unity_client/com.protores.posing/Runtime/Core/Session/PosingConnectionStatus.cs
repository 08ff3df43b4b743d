#nullable enable
namespace ProtoRes.Posing.Session
{
    /// <summary>A snapshot of a <see cref="PosingConnection"/> for display (immutable).</summary>
    public sealed class PosingConnectionStatus
    {
        /// <summary>Connecting, Connected, Reconnecting, Closed, Failed (the drag stream's state; "Connected" between drags).</summary>
        public string State { get; }

        /// <summary>The server's model id (GetInfo), e.g. "default-1a2b3c4d".</summary>
        public string ModelId { get; }

        /// <summary>Round trip of the newest answer (send to answer), milliseconds; negative before the first.</summary>
        public double LatencyMilliseconds { get; }

        /// <summary>Requests sent in the current (or last) drag.</summary>
        public ulong Sent { get; }

        /// <summary>Of those, answered.</summary>
        public ulong Answered { get; }

        /// <summary>Of those, replaced by a newer one before the server solved them (latest wins).</summary>
        public ulong Skipped { get; }

        /// <summary>Of those, lost (stream closed or reconnected before an answer).</summary>
        public ulong Dropped { get; }

        /// <summary>The newest error (the server's status code and field message), or null.</summary>
        public string? LastError { get; }

        /// <summary>Builds a snapshot.</summary>
        public PosingConnectionStatus(string state, string modelId, double latencyMilliseconds, ulong sent, ulong answered,
            ulong skipped, ulong dropped, string? lastError)
        {
            State = state;
            ModelId = modelId;
            LatencyMilliseconds = latencyMilliseconds;
            Sent = sent;
            Answered = answered;
            Skipped = skipped;
            Dropped = dropped;
            LastError = lastError;
        }
    }
}
