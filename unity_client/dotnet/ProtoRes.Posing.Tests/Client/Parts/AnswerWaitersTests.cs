using System.Linq;
using ProtoRes.Posing.Client;
using Xunit;

namespace ProtoRes.Posing.Tests.Client.Parts
{
    /// <summary>Who waits for which answer: an answer satisfies every wait for it or an older request.</summary>
    public class AnswerWaitersTests
    {
        [Fact]
        public void AnAnswerSatisfiesTheWaitsForItAndForOlderRequests()
        {
            var waiters = new AnswerWaiters();
            var three = waiters.Add(3);
            var five = waiters.Add(5);
            var eight = waiters.Add(8);
            var ready = waiters.TakeSatisfiedBy(5);
            Assert.NotNull(ready);
            Assert.Equal(new[] { three, five }, ready!.ToArray());
            Assert.Equal(1, waiters.Count);
            Assert.Equal(new[] { eight }, waiters.TakeAll());
        }

        [Fact]
        public void AnOlderAnswerSatisfiesNobodyNewer()
        {
            var waiters = new AnswerWaiters();
            waiters.Add(4);
            Assert.Null(waiters.TakeSatisfiedBy(3));
            Assert.Equal(1, waiters.Count);
        }

        [Fact]
        public void ARemovedWaiterIsNotTakenAndTakeAllEmpties()
        {
            var waiters = new AnswerWaiters();
            var gone = waiters.Add(1);
            var kept = waiters.Add(2);
            waiters.Remove(gone);
            Assert.Equal(new[] { kept }, waiters.TakeSatisfiedBy(9)!.ToArray());
            waiters.Add(10);
            Assert.Single(waiters.TakeAll());
            Assert.Equal(0, waiters.Count);
            Assert.Empty(waiters.TakeAll());
        }

        [Fact]
        public void AWaitersTaskCompletesAsynchronously()
        {
            // Completing under the session's lock must not run the awaiting caller inline.
            var waiter = new AnswerWaiters().Add(1);
            Assert.True((waiter.Completion.Task.CreationOptions & System.Threading.Tasks.TaskCreationOptions.RunContinuationsAsynchronously) != 0);
        }
    }
}
