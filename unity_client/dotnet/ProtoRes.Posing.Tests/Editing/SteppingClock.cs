using System;
using System.Threading;
using System.Threading.Tasks;
using ProtoRes.Posing.Client;

namespace ProtoRes.Posing.Tests.Editing
{
    /// <summary>A clock that moves only when told (<see cref="Advance"/>); a delay moves it on by itself and ends at once (the undo ledger never waits).</summary>
    public sealed class SteppingClock : IClock
    {
        /// <inheritdoc />
        public DateTime UtcNow { get; private set; } = new DateTime(2026, 1, 1, 0, 0, 0, DateTimeKind.Utc);

        /// <summary>Moves the time on.</summary>
        public void Advance(TimeSpan by) => UtcNow += by;

        /// <inheritdoc />
        public Task Delay(TimeSpan delay, CancellationToken cancellationToken)
        {
            Advance(delay);
            return Task.CompletedTask;
        }
    }
}
