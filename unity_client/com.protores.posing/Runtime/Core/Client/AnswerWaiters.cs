#nullable enable
using System.Collections.Generic;
using System.Threading.Tasks;
using ProtoRes.Posing.Kinematics;

namespace ProtoRes.Posing.Client
{
    /// <summary>
    /// The callers of <see cref="DragSession.WaitForAnswerAsync"/>: each waits for the first answer
    /// whose sequence is at least its own (an answer to a newer request stands in for older
    /// ones). Not thread-safe: the owner locks, and completes the tasks outside its lock
    /// (their continuations run asynchronously anyway).
    /// </summary>
    internal sealed class AnswerWaiters
    {
        private readonly List<Waiter> _waiters = new List<Waiter>();

        /// <summary>Callers waiting.</summary>
        public int Count => _waiters.Count;

        /// <summary>Adds a caller waiting for <paramref name="sequence"/> or a newer answer.</summary>
        public Waiter Add(ulong sequence)
        {
            var waiter = new Waiter(sequence);
            _waiters.Add(waiter);
            return waiter;
        }

        /// <summary>Forgets a caller that stopped waiting (timeout, cancellation).</summary>
        public void Remove(Waiter waiter) => _waiters.Remove(waiter);

        /// <summary>Takes out the callers that the answer to <paramref name="sequence"/> satisfies; null when none.</summary>
        public List<Waiter>? TakeSatisfiedBy(ulong sequence)
        {
            List<Waiter>? ready = null;
            foreach (var waiter in _waiters)
            {
                if (waiter.Sequence <= sequence)
                    (ready ??= new List<Waiter>()).Add(waiter);
            }
            if (ready != null)
                foreach (var waiter in ready)
                    _waiters.Remove(waiter);
            return ready;
        }

        /// <summary>Takes out every caller (the session failed or was disposed).</summary>
        public Waiter[] TakeAll()
        {
            var all = _waiters.ToArray();
            _waiters.Clear();
            return all;
        }

        /// <summary>One caller: the sequence it waits for and the task it awaits.</summary>
        internal sealed class Waiter
        {
            public Waiter(ulong sequence)
            {
                Sequence = sequence;
                Completion = new TaskCompletionSource<SolvedPose>(TaskCreationOptions.RunContinuationsAsynchronously);
            }

            /// <summary>The oldest sequence whose answer satisfies this caller.</summary>
            public ulong Sequence { get; }

            /// <summary>Completed with the answer, or faulted/cancelled.</summary>
            public TaskCompletionSource<SolvedPose> Completion { get; }
        }
    }
}
