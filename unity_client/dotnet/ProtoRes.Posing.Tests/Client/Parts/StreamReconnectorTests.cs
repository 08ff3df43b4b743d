using System;
using System.Collections.Generic;
using System.IO;
using System.Threading;
using System.Threading.Tasks;
using Grpc.Core;
using ProtoRes.Posing.Client;
using Xunit;

namespace ProtoRes.Posing.Tests.Client.Parts
{
    /// <summary>
    /// The reconnect loop on its own: a recording clock (no real waits) and a scripted handshake
    /// stand in for the server, which ReconnectTests covers end to end.
    /// </summary>
    public class StreamReconnectorTests
    {
        private static readonly PoseServiceException Unavailable =
            new PoseServiceException("GetInfo", StatusCode.Unavailable, "connection refused");

        private static ReconnectPolicy Policy(int? maxAttempts) => new ReconnectPolicy
        {
            InitialDelay = TimeSpan.FromMilliseconds(100),
            Multiplier = 2,
            MaxDelay = TimeSpan.FromMilliseconds(350),
            MaxAttempts = maxAttempts,
        };

        private static Func<CancellationToken, Task> Handshakes(params Exception?[] outcomes)
        {
            var queue = new Queue<Exception?>(outcomes);
            return _ =>
            {
                var outcome = queue.Count > 0 ? queue.Dequeue() : null;
                return outcome == null ? Task.CompletedTask : Task.FromException(outcome);
            };
        }

        [Fact]
        public async Task WaitsOutTheBackoffUntilAHandshakeSucceeds()
        {
            var clock = new RecordingClock();
            var reconnector = new StreamReconnector(Policy(null), clock, Handshakes(Unavailable, Unavailable, null));
            Assert.Null(await reconnector.RunAsync(Unavailable, CancellationToken.None));
            Assert.Equal(new[] { 100.0, 200.0, 350.0 }, ToMilliseconds(clock.Delays));
            Assert.Equal(3, reconnector.Attempts);
        }

        [Fact]
        public async Task GivesUpAfterThePolicysAttemptsNamingTheLastError()
        {
            var clock = new RecordingClock();
            var reconnector = new StreamReconnector(Policy(2), clock, Handshakes(Unavailable, Unavailable, Unavailable));
            var failure = await reconnector.RunAsync(Unavailable, CancellationToken.None);
            var service = Assert.IsType<PoseServiceException>(failure);
            Assert.Equal(StatusCode.Unavailable, service.StatusCode);
            Assert.Contains("gave up reconnecting after 2 attempt(s)", service.Message);
            Assert.Same(Unavailable, service.InnerException);
            Assert.Equal(2, clock.Delays.Count);
        }

        [Fact]
        public async Task AttemptsRunAcrossBreaksUntilAnAnswerResetsThem()
        {
            var clock = new RecordingClock();
            var reconnector = new StreamReconnector(Policy(3), clock, Handshakes(null, null, null));
            Assert.Null(await reconnector.RunAsync(Unavailable, CancellationToken.None));
            Assert.Null(await reconnector.RunAsync(Unavailable, CancellationToken.None));
            Assert.Equal(new[] { 100.0, 200.0 }, ToMilliseconds(clock.Delays)); // the second break starts further in
            reconnector.ResetAttempts();
            Assert.Null(await reconnector.RunAsync(Unavailable, CancellationToken.None));
            Assert.Equal(100.0, clock.Delays[2].TotalMilliseconds);
        }

        [Fact]
        public async Task AnErrorAReconnectCannotFixEndsTheLoopAtOnce()
        {
            var denied = new PoseServiceException("GetInfo", StatusCode.PermissionDenied, "bad token");
            var clock = new RecordingClock();
            var reconnector = new StreamReconnector(Policy(null), clock, Handshakes(denied));
            Assert.Same(denied, await reconnector.RunAsync(Unavailable, CancellationToken.None));
            Assert.Single(clock.Delays);
        }

        [Fact]
        public async Task CancellationStopsTheLoop()
        {
            using var cancelled = new CancellationTokenSource();
            cancelled.Cancel();
            var reconnector = new StreamReconnector(Policy(null), new RecordingClock(), Handshakes());
            await Assert.ThrowsAnyAsync<OperationCanceledException>(() => reconnector.RunAsync(Unavailable, cancelled.Token));
        }

        [Theory]
        [InlineData(StatusCode.Unavailable, false, true)]
        [InlineData(StatusCode.Aborted, false, true)]
        [InlineData(StatusCode.Internal, true, true)]
        [InlineData(StatusCode.Internal, false, false)]
        [InlineData(StatusCode.Unknown, true, true)]
        [InlineData(StatusCode.Cancelled, true, true)]
        [InlineData(StatusCode.InvalidArgument, true, false)]
        [InlineData(StatusCode.PermissionDenied, false, false)]
        public void ClassifiesWhatAReconnectCanFix(StatusCode code, bool transportCause, bool reconnectable)
        {
            var error = new PoseServiceException("SolveStream", code, "x", transportCause ? new IOException("reset") : null);
            Assert.Equal(reconnectable, StreamBreaks.IsReconnectable(error));
        }

        [Fact]
        public void OnlyThePackagesServiceErrorsAreReconnectable() =>
            Assert.False(StreamBreaks.IsReconnectable(new IOException("reset")));

        private static double[] ToMilliseconds(IReadOnlyList<TimeSpan> delays)
        {
            var result = new double[delays.Count];
            for (var i = 0; i < delays.Count; i++)
                result[i] = delays[i].TotalMilliseconds;
            return result;
        }
    }
}
