#nullable enable
using System;
using ProtoRes.Posing.Client;

namespace ProtoRes.Posing.Session
{
    /// <summary>A snapshot of a <see cref="PosingConnection"/> for display (immutable).</summary>
    public sealed class PosingConnectionStatus
    {
        private static readonly DragCounters NoDrag = new DragCounters(0, 0, 0, 0, 0, 0, 0);

        /// <summary>
        /// The open drag stream's state while a drag is open; <see cref="ConnectionState.Connected"/>
        /// between drags; <see cref="ConnectionState.Closed"/> once disposed.
        /// </summary>
        public ConnectionState State { get; }

        /// <summary>The server's model id (GetInfo), e.g. "default-1a2b3c4d".</summary>
        public string ModelId { get; }

        /// <summary>
        /// Round trip of the newest answer: for a streamed one the <see cref="DragSession.LastRoundTrip"/>
        /// of its session, for a one-off solve the call's duration. Null before the first.
        /// </summary>
        public TimeSpan? RoundTrip { get; }

        /// <summary><see cref="RoundTrip"/> in milliseconds; negative before the first answer.</summary>
        public double LatencyMilliseconds => RoundTrip.HasValue ? RoundTrip.Value.TotalMilliseconds : -1;

        /// <summary>The current (or last) drag session's own <see cref="DragSession.Counters"/>; all zero before the first drag.</summary>
        public DragCounters Counters { get; }

        /// <summary>Requests sent in the current (or last) drag (<see cref="DragCounters.Sent"/>).</summary>
        public ulong Sent => Counters.Sent;

        /// <summary>Of those, answered.</summary>
        public ulong Answered => Counters.Answered;

        /// <summary>Of those, replaced by a newer one before the server solved them (latest wins).</summary>
        public ulong Skipped => Counters.Skipped;

        /// <summary>Of those, lost (stream closed or reconnected before an answer).</summary>
        public ulong Dropped => Counters.Dropped;

        /// <summary>The newest error (the server's status code and field message), or null.</summary>
        public string? LastError { get; }

        /// <summary>Builds a snapshot; <paramref name="counters"/> null = before the first drag.</summary>
        public PosingConnectionStatus(ConnectionState state, string modelId, TimeSpan? roundTrip, DragCounters? counters,
            string? lastError)
        {
            State = state;
            ModelId = modelId;
            RoundTrip = roundTrip;
            Counters = counters ?? NoDrag;
            LastError = lastError;
        }
    }
}
