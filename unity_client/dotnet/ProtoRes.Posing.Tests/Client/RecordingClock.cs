using System;
using System.Collections.Generic;
using System.Threading;
using System.Threading.Tasks;
using ProtoRes.Posing.Client;

namespace ProtoRes.Posing.Tests.Client
{
    /// <summary>A fake clock: records every requested delay and lets it pass at once, advancing its time.</summary>
    public sealed class RecordingClock : IClock
    {
        private readonly object _gate = new object();
        private readonly List<TimeSpan> _delays = new List<TimeSpan>();
        private DateTime _now = new DateTime(2026, 1, 1, 0, 0, 0, DateTimeKind.Utc);

        /// <summary>The delays asked for, in order.</summary>
        public IReadOnlyList<TimeSpan> Delays
        {
            get { lock (_gate) return _delays.ToArray(); }
        }

        /// <inheritdoc />
        public DateTime UtcNow
        {
            get { lock (_gate) return _now; }
        }

        /// <inheritdoc />
        public Task Delay(TimeSpan delay, CancellationToken cancellationToken)
        {
            cancellationToken.ThrowIfCancellationRequested();
            lock (_gate)
            {
                _delays.Add(delay);
                _now += delay;
            }
            return Task.CompletedTask;
        }
    }
}
