#nullable enable
using System;
using System.Threading;
using System.Threading.Tasks;

namespace ProtoRes.Posing.Client
{
    /// <summary>
    /// The time source of reconnect backoff, injectable so tests can check the schedule
    /// without waiting for it.
    /// </summary>
    public interface IClock
    {
        /// <summary>The current time (UTC).</summary>
        DateTime UtcNow { get; }

        /// <summary>Completes after <paramref name="delay"/>, or cancels with <paramref name="cancellationToken"/>.</summary>
        Task Delay(TimeSpan delay, CancellationToken cancellationToken);
    }
}
