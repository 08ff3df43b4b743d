using System;
using System.Diagnostics;
using ProtoRes.Posing.Client;
using Xunit;

namespace ProtoRes.Posing.Tests.Client.Parts
{
    /// <summary>Round trips: from a request's first send to its own answer.</summary>
    public class RoundTripTimerTests
    {
        private static long Ticks(double seconds) => (long)(seconds * Stopwatch.Frequency);

        [Fact]
        public void TimesAnAnswerFromItsRequestsSend()
        {
            var timer = new RoundTripTimer();
            timer.Written(1, Ticks(1.0));
            var roundTrip = timer.Answered(1, Ticks(1.25));
            Assert.NotNull(roundTrip);
            Assert.Equal(0.25, roundTrip!.Value.TotalSeconds, 6);
            Assert.Equal(roundTrip, timer.Last);
            Assert.Equal(0, timer.InFlight);
        }

        [Fact]
        public void AnAnswerStandingInForSkippedOnesTimesOnlyItself()
        {
            var timer = new RoundTripTimer();
            timer.Written(1, Ticks(1.0));
            timer.Written(2, Ticks(2.0));
            timer.Written(3, Ticks(3.0));
            Assert.Equal(1.5, timer.Answered(3, Ticks(4.5))!.Value.TotalSeconds, 6);
            Assert.Equal(0, timer.InFlight);
        }

        [Fact]
        public void AnAnswerToAnUntimedRequestHasNoRoundTrip()
        {
            var timer = new RoundTripTimer();
            Assert.Null(timer.Answered(7, Ticks(1.0)));
            Assert.Null(timer.Last);
        }

        [Fact]
        public void AResendKeepsItsFirstSendTime()
        {
            var timer = new RoundTripTimer();
            timer.Written(4, Ticks(1.0));
            timer.Written(4, Ticks(3.0)); // written again after a reconnect
            Assert.Equal(1, timer.InFlight);
            Assert.Equal(2.5, timer.Answered(4, Ticks(3.5))!.Value.TotalSeconds, 6);
        }

        [Fact]
        public void ForgetsTheOldestBeyondItsCap()
        {
            var timer = new RoundTripTimer();
            for (ulong sequence = 1; sequence <= RoundTripTimer.MaxInFlight + 10; sequence++)
                timer.Written(sequence, Ticks(sequence));
            Assert.Equal(RoundTripTimer.MaxInFlight, timer.InFlight);
            Assert.Null(timer.Answered(5, Ticks(2000)));
        }
    }
}
