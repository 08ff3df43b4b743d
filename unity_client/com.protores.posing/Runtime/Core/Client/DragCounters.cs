#nullable enable
namespace ProtoRes.Posing.Client
{
    /// <summary>
    /// A snapshot of a <see cref="DragSession"/>'s request accounting. Once the session is
    /// idle (every sent request answered, skipped or dropped):
    /// <c>Answered + Skipped + Dropped == Sent</c>.
    /// </summary>
    public sealed class DragCounters
    {
        /// <summary>Requests passed to <see cref="DragSession.Send"/>.</summary>
        public ulong Sent { get; }

        /// <summary>Answers received.</summary>
        public ulong Answered { get; }

        /// <summary>Requests the server replaced by newer ones (the sum of the answers' <c>skipped</c>).</summary>
        public ulong Skipped { get; }

        /// <summary>
        /// Requests the client let go: replaced by a newer one before it could be written, or
        /// written to a stream that broke before answering (only the newest is resent).
        /// </summary>
        public ulong Dropped { get; }

        /// <summary>Requests written to a stream, resends after a reconnect included.</summary>
        public ulong Written { get; }

        /// <summary>Requests waiting to be written: 0 or 1.</summary>
        public int Unsent { get; }

        /// <summary>Streams opened again after a break.</summary>
        public int Reconnects { get; }

        /// <summary>Builds a snapshot.</summary>
        public DragCounters(ulong sent, ulong answered, ulong skipped, ulong dropped, ulong written, int unsent, int reconnects)
        {
            Sent = sent;
            Answered = answered;
            Skipped = skipped;
            Dropped = dropped;
            Written = written;
            Unsent = unsent;
            Reconnects = reconnects;
        }

        /// <summary>Whether <c>Answered + Skipped + Dropped == Sent</c>.</summary>
        public bool IsBalanced => Answered + Skipped + Dropped == Sent;

        /// <inheritdoc />
        public override string ToString() =>
            $"sent {Sent}, answered {Answered}, skipped {Skipped}, dropped {Dropped}, written {Written}, unsent {Unsent}, reconnects {Reconnects}";
    }
}
