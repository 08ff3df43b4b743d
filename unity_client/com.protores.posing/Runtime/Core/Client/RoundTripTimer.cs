#nullable enable
using System;
using System.Collections.Generic;
using System.Diagnostics;

namespace ProtoRes.Posing.Client
{
    /// <summary>
    /// Times each written request from its send to its own answer (an answer standing in for
    /// skipped requests times only itself). Timestamps are <see cref="Stopwatch.GetTimestamp"/>
    /// ticks. Keeps at most <see cref="MaxInFlight"/> entries. Not thread-safe: the owner locks.
    /// </summary>
    internal sealed class RoundTripTimer
    {
        /// <summary>The most requests timed at once (the oldest are forgotten beyond).</summary>
        public const int MaxInFlight = 1024;

        private readonly Queue<(ulong Sequence, long SentAt)> _inFlight = new Queue<(ulong, long)>();
        private ulong _lastTimed;

        /// <summary>The round trip of the newest timed answer, else null.</summary>
        public TimeSpan? Last { get; private set; }

        /// <summary>Requests written and not yet answered (as far as the timer knows).</summary>
        public int InFlight => _inFlight.Count;

        /// <summary>A request was written; a resend keeps its first entry, and so its first send time.</summary>
        public void Written(ulong sequence, long sentAt)
        {
            if (sequence <= _lastTimed)
                return;
            _lastTimed = sequence;
            _inFlight.Enqueue((sequence, sentAt));
            if (_inFlight.Count > MaxInFlight)
                _inFlight.Dequeue();
        }

        /// <summary>The answer to <paramref name="sequence"/> arrived: its round trip if it was timed, else null.</summary>
        public TimeSpan? Answered(ulong sequence, long arrivedAt)
        {
            while (_inFlight.Count > 0 && _inFlight.Peek().Sequence < sequence)
                _inFlight.Dequeue();
            if (_inFlight.Count == 0 || _inFlight.Peek().Sequence != sequence)
                return null;
            var roundTrip = TimeSpan.FromSeconds((arrivedAt - _inFlight.Dequeue().SentAt) / (double)Stopwatch.Frequency);
            Last = roundTrip;
            return roundTrip;
        }
    }
}
