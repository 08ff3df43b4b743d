using System;
using System.Collections.Generic;
using System.Threading;
using System.Threading.Tasks;
using ProtoRes.Posing.Client;

namespace ProtoRes.Posing.Tests.Session
{
    /// <summary>A fake clock whose delays end only when the test advances it past their due time.</summary>
    public sealed class ManualClock : IClock
    {
        private readonly object _gate = new object();
        private readonly List<(DateTime Due, TaskCompletionSource<bool> Done)> _waiting = new List<(DateTime, TaskCompletionSource<bool>)>();
        private DateTime _now = new DateTime(2026, 1, 1, 0, 0, 0, DateTimeKind.Utc);

        /// <inheritdoc />
        public DateTime UtcNow
        {
            get { lock (_gate) return _now; }
        }

        /// <summary>Delays not yet ended or cancelled.</summary>
        public int Waiting
        {
            get
            {
                lock (_gate)
                {
                    _waiting.RemoveAll(w => w.Done.Task.IsCompleted);
                    return _waiting.Count;
                }
            }
        }

        /// <inheritdoc />
        public Task Delay(TimeSpan delay, CancellationToken cancellationToken)
        {
            cancellationToken.ThrowIfCancellationRequested();
            var done = new TaskCompletionSource<bool>(TaskCreationOptions.RunContinuationsAsynchronously);
            lock (_gate)
            {
                if (delay <= TimeSpan.Zero)
                    return Task.CompletedTask;
                _waiting.Add((_now + delay, done));
            }
            cancellationToken.Register(() => done.TrySetCanceled(cancellationToken));
            return done.Task;
        }

        /// <summary>Moves time on and ends every delay now due.</summary>
        public void Advance(TimeSpan by)
        {
            var due = new List<TaskCompletionSource<bool>>();
            lock (_gate)
            {
                _now += by;
                foreach (var w in _waiting)
                    if (w.Due <= _now)
                        due.Add(w.Done);
                _waiting.RemoveAll(w => w.Due <= _now);
            }
            foreach (var done in due)
                done.TrySetResult(true);
        }
    }
}
