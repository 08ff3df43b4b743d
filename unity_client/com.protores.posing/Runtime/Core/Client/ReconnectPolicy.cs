#nullable enable
using System;

namespace ProtoRes.Posing.Client
{
    /// <summary>
    /// Exponential backoff between reconnect attempts: attempt <c>n</c> (0-based) waits
    /// <c>min(InitialDelay · Multiplier^n, MaxDelay)</c>, optionally spread by ± <see cref="Jitter"/>.
    /// Jitter is off by default so the schedule is exact and testable.
    /// </summary>
    public sealed class ReconnectPolicy
    {
        /// <summary>The wait before the first attempt (default 0.1 s).</summary>
        public TimeSpan InitialDelay { get; set; } = TimeSpan.FromSeconds(0.1);

        /// <summary>Each attempt waits this many times longer than the one before (default 2).</summary>
        public double Multiplier { get; set; } = 2.0;

        /// <summary>The longest wait (default 5 s).</summary>
        public TimeSpan MaxDelay { get; set; } = TimeSpan.FromSeconds(5);

        /// <summary>Attempts before giving up (the session then fails); null = never give up.</summary>
        public int? MaxAttempts { get; set; }

        /// <summary>Relative spread in [0, 1): each delay is scaled by a random factor in [1 − Jitter, 1 + Jitter]. 0 = off.</summary>
        public double Jitter { get; set; }

        /// <summary>Whether a broken stream reconnects at all (default true).</summary>
        public bool Enabled { get; set; } = true;

        /// <summary>The wait before attempt <paramref name="attempt"/> (0-based), without jitter.</summary>
        public TimeSpan DelayBefore(int attempt)
        {
            if (attempt < 0)
                throw new ArgumentOutOfRangeException(nameof(attempt), attempt, "attempt numbers start at 0");
            Validate();
            var seconds = InitialDelay.TotalSeconds * Math.Pow(Multiplier, attempt);
            var max = MaxDelay.TotalSeconds;
            // Pow overflows to infinity for long outages; the cap handles it.
            return TimeSpan.FromSeconds(double.IsNaN(seconds) || seconds > max ? max : seconds);
        }

        /// <summary>The wait before attempt <paramref name="attempt"/>, with jitter drawn from <paramref name="random"/>.</summary>
        public TimeSpan DelayBefore(int attempt, Random random)
        {
            var delay = DelayBefore(attempt);
            if (Jitter <= 0)
                return delay;
            var factor = 1.0 + Jitter * (2.0 * random.NextDouble() - 1.0);
            return TimeSpan.FromTicks((long)(delay.Ticks * factor));
        }

        /// <summary>Throws <see cref="ArgumentException"/> when a setting is out of range.</summary>
        public void Validate()
        {
            if (InitialDelay < TimeSpan.Zero)
                throw new ArgumentException($"ReconnectPolicy.InitialDelay must be >= 0, got {InitialDelay}");
            if (MaxDelay < InitialDelay)
                throw new ArgumentException($"ReconnectPolicy.MaxDelay ({MaxDelay}) must be >= InitialDelay ({InitialDelay})");
            if (!(Multiplier >= 1.0))
                throw new ArgumentException($"ReconnectPolicy.Multiplier must be >= 1, got {Multiplier}");
            if (MaxAttempts.HasValue && MaxAttempts.Value < 0)
                throw new ArgumentException($"ReconnectPolicy.MaxAttempts must be >= 0 or null, got {MaxAttempts}");
            if (!(Jitter >= 0 && Jitter < 1))
                throw new ArgumentException($"ReconnectPolicy.Jitter must be in [0, 1), got {Jitter}");
        }
    }
}
