#nullable enable

namespace ProtoRes.Posing.Client
{
    /// <summary>
    /// The request accounting of a <see cref="DragSession"/>: every sent request ends up
    /// answered, skipped by the server or dropped by the client, so once the newest request
    /// is answered <c>Answered + Skipped + Dropped == Sent</c>. Not thread-safe: the owner locks.
    /// </summary>
    internal sealed class DragAccounting
    {
        private ulong _sent, _answered, _skipped, _dropped, _written;
        private ulong _writtenOnStream, _accountedOnStream;
        private int _reconnects;

        /// <summary>A request went into the slot; <paramref name="replacedUnsent"/> when it pushed an unsent one out.</summary>
        public void Sent(bool replacedUnsent)
        {
            _sent++;
            if (replacedUnsent)
                _dropped++;
        }

        /// <summary>A request (a resend included) was written to the current stream.</summary>
        public void Written()
        {
            _written++;
            _writtenOnStream++;
        }

        /// <summary>An answer arrived that stands for itself and <paramref name="skipped"/> older requests.</summary>
        public void Answered(uint skipped)
        {
            _answered++;
            _skipped += skipped;
            _accountedOnStream += 1 + (ulong)skipped;
        }

        /// <summary>A new stream opened: nothing is written on it yet.</summary>
        public void StreamStarted()
        {
            _writtenOnStream = 0;
            _accountedOnStream = 0;
        }

        /// <summary>
        /// Settles a broken stream: the requests written on it and neither answered nor skipped
        /// are dropped, except one when <paramref name="canResendNewest"/> (the newest written is
        /// unanswered and the slot is free). Returns whether that one is to be resent.
        /// </summary>
        public bool SettleBreak(bool canResendNewest)
        {
            var unaccounted = _writtenOnStream > _accountedOnStream ? _writtenOnStream - _accountedOnStream : 0;
            var resend = canResendNewest && unaccounted > 0;
            if (resend)
                unaccounted--;
            _dropped += unaccounted;
            _writtenOnStream = 0;
            _accountedOnStream = 0;
            return resend;
        }

        /// <summary>A stream was opened again after a break.</summary>
        public void Reconnected() => _reconnects++;

        /// <summary>The counters now, with <paramref name="unsent"/> requests in the slot.</summary>
        public DragCounters Snapshot(int unsent) =>
            new DragCounters(_sent, _answered, _skipped, _dropped, _written, unsent, _reconnects);
    }
}
