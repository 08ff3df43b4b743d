using ProtoRes.Posing.Client;
using Xunit;

namespace ProtoRes.Posing.Tests.Client.Parts
{
    /// <summary>The drag session's counters: Answered + Skipped + Dropped == Sent once the newest is answered.</summary>
    public class DragAccountingTests
    {
        private static void AssertBalanced(DragCounters counters) =>
            Assert.Equal(counters.Sent, counters.Answered + counters.Skipped + counters.Dropped);

        [Fact]
        public void ReplacedInTheSlotCountsAsDropped()
        {
            var accounting = new DragAccounting();
            accounting.Sent(replacedUnsent: false);
            accounting.Sent(replacedUnsent: true);
            accounting.Sent(replacedUnsent: true);
            accounting.Written();
            accounting.Answered(skipped: 0);
            var counters = accounting.Snapshot(unsent: 0);
            Assert.Equal((3UL, 1UL, 0UL, 2UL, 1UL), (counters.Sent, counters.Answered, counters.Skipped, counters.Dropped, counters.Written));
            AssertBalanced(counters);
        }

        [Fact]
        public void AnAnswerStandingInForSkippedRequestsAccountsForThem()
        {
            var accounting = new DragAccounting();
            for (var i = 0; i < 4; i++)
            {
                accounting.Sent(replacedUnsent: false);
                accounting.Written();
            }
            accounting.Answered(skipped: 3);
            var counters = accounting.Snapshot(unsent: 0);
            Assert.Equal((1UL, 3UL), (counters.Answered, counters.Skipped));
            AssertBalanced(counters);
        }

        [Fact]
        public void ABreakDropsTheUnansweredAndKeepsTheNewestForResending()
        {
            var accounting = new DragAccounting();
            accounting.StreamStarted();
            for (var i = 0; i < 5; i++)
            {
                accounting.Sent(replacedUnsent: false);
                accounting.Written();
            }
            accounting.Answered(skipped: 1); // 2 of 5 accounted for on this stream
            Assert.True(accounting.SettleBreak(canResendNewest: true));
            var counters = accounting.Snapshot(unsent: 1);
            Assert.Equal(2UL, counters.Dropped); // 3 unaccounted, the newest goes back
            Assert.Equal(counters.Sent, counters.Answered + counters.Skipped + counters.Dropped + (ulong)counters.Unsent);

            // The resend is written on the next stream and answered: balanced again.
            accounting.Reconnected();
            accounting.StreamStarted();
            accounting.Written();
            accounting.Answered(skipped: 0);
            counters = accounting.Snapshot(unsent: 0);
            Assert.Equal((6UL, 1), (counters.Written, counters.Reconnects));
            AssertBalanced(counters);
        }

        [Fact]
        public void ABreakWithANewerRequestWaitingDropsEveryUnanswered()
        {
            var accounting = new DragAccounting();
            accounting.StreamStarted();
            accounting.Sent(replacedUnsent: false);
            accounting.Written();
            accounting.Sent(replacedUnsent: false);
            accounting.Written();
            accounting.Sent(replacedUnsent: false); // waits in the slot
            Assert.False(accounting.SettleBreak(canResendNewest: false));
            Assert.Equal(2UL, accounting.Snapshot(unsent: 1).Dropped);
        }

        [Fact]
        public void ABreakAfterEverythingWasAnsweredResendsNothing()
        {
            var accounting = new DragAccounting();
            accounting.StreamStarted();
            accounting.Sent(replacedUnsent: false);
            accounting.Written();
            accounting.Answered(skipped: 0);
            Assert.False(accounting.SettleBreak(canResendNewest: true));
            var counters = accounting.Snapshot(unsent: 0);
            Assert.Equal(0UL, counters.Dropped);
            AssertBalanced(counters);
        }

        [Fact]
        public void ANewStreamForgetsTheOldStreamsWrites()
        {
            var accounting = new DragAccounting();
            accounting.StreamStarted();
            accounting.Sent(replacedUnsent: false);
            accounting.Written();
            accounting.StreamStarted();
            Assert.False(accounting.SettleBreak(canResendNewest: true));
            Assert.Equal(0UL, accounting.Snapshot(unsent: 0).Dropped);
        }
    }
}
