#nullable enable
using System;
using System.Threading;
using System.Threading.Tasks;
using Grpc.Core;

namespace ProtoRes.Posing.Client
{
    /// <summary>
    /// The reconnect loop of a <see cref="DragSession"/>: waits out the <see cref="ReconnectPolicy"/>'s
    /// backoff and repeats the handshake until the server is back or the policy gives up. The
    /// attempt count runs across breaks and restarts at 0 with each answer
    /// (<see cref="ResetAttempts"/>), so a server that accepts streams but never answers still
    /// runs out the policy. Thread-safe.
    /// </summary>
    internal sealed class StreamReconnector
    {
        private readonly ReconnectPolicy _policy;
        private readonly IClock _clock;
        private readonly Func<CancellationToken, Task> _handshake;
        private readonly Random _random = new Random();
        private int _attempt;

        /// <summary>Builds the loop; <paramref name="handshake"/> repeats the client's handshake.</summary>
        public StreamReconnector(ReconnectPolicy policy, IClock clock, Func<CancellationToken, Task> handshake)
        {
            _policy = policy;
            _clock = clock;
            _handshake = handshake;
        }

        /// <summary>Attempts made since the last answer.</summary>
        public int Attempts => Volatile.Read(ref _attempt);

        /// <summary>An answer arrived: the next break starts with the first delay again.</summary>
        public void ResetAttempts() => Interlocked.Exchange(ref _attempt, 0);

        /// <summary>
        /// Backoff and handshake until one succeeds: null then, else the reason to give up (the
        /// policy's attempts spent, or an error a reconnect cannot fix). Throws
        /// <see cref="OperationCanceledException"/> when <paramref name="token"/> is cancelled.
        /// </summary>
        public async Task<Exception?> RunAsync(Exception cause, CancellationToken token)
        {
            var last = cause;
            while (true)
            {
                var attempt = Attempts;
                if (_policy.MaxAttempts.HasValue && attempt >= _policy.MaxAttempts.Value)
                    return new PoseServiceException("SolveStream", StatusCode.Unavailable,
                        $"gave up reconnecting after {attempt} attempt(s); last error: {last.Message}", last);
                TimeSpan delay;
                lock (_random)
                    delay = _policy.DelayBefore(attempt, _random);
                Interlocked.Exchange(ref _attempt, attempt + 1);
                await _clock.Delay(delay, token).ConfigureAwait(false);
                token.ThrowIfCancellationRequested();
                try
                {
                    await _handshake(token).ConfigureAwait(false);
                }
                catch (PoseServiceException error) when (StreamBreaks.IsReconnectable(error) && !token.IsCancellationRequested)
                {
                    last = error;
                    continue;
                }
                catch (Exception error) when (!(error is OperationCanceledException) && !token.IsCancellationRequested)
                {
                    return error;
                }
                return null;
            }
        }
    }
}
