#nullable enable
using System;
using System.Threading;
using System.Threading.Tasks;

namespace ProtoRes.Posing.Client
{
    /// <summary>The real clock: <see cref="DateTime.UtcNow"/> and <see cref="Task.Delay(TimeSpan, CancellationToken)"/>.</summary>
    public sealed class SystemClock : IClock
    {
        /// <summary>The one instance (the clock has no state).</summary>
        public static SystemClock Instance { get; } = new SystemClock();

        private SystemClock()
        {
        }

        /// <inheritdoc />
        public DateTime UtcNow => DateTime.UtcNow;

        /// <inheritdoc />
        public Task Delay(TimeSpan delay, CancellationToken cancellationToken) =>
            delay <= TimeSpan.Zero ? Task.CompletedTask : Task.Delay(delay, cancellationToken);
    }
}
