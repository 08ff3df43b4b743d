#nullable enable
using System;
using ProtoRes.Posing.Client;

namespace ProtoRes.Posing.Editing
{
    /// <summary>
    /// Decides, for the editor, which answers of the pose service may touch the scene and in
    /// which undo group, so that undo can be trusted: one drag (its pin moves and its answers) is
    /// one undo step; a click's one-off solve is applied when it arrives, into the click's group
    /// kept open for <see cref="SettleWindow"/>, without blocking the main thread; an answer to a
    /// request sent before the last undo or redo is dropped (it would re-pose the character the
    /// user just restored and clear redo).
    /// </summary>
    /// <remarks>
    /// One ledger per undo stack (Unity has one). Engine-free: the host (the editor) passes its
    /// undo group ids in, calls <see cref="UndoRedoPerformed"/> from <c>Undo.undoRedoPerformed</c>,
    /// tags each request with <see cref="IssueRequest"/>, asks <see cref="Accept"/> for each answer
    /// and collapses the group <see cref="TryCloseDue"/> or <see cref="Close"/> hands back. Not
    /// thread-safe by design: the editor calls it from the main thread only. A settling group is
    /// collapsed from its first id to the current one, so an unrelated edit made inside the short
    /// window (before the answer) would join the posing step; the window is kept short for that.
    /// </remarks>
    public sealed class UndoLedger
    {
        /// <summary>How long a group stays open after a drag or one-off solve for its answer by default.</summary>
        public static readonly TimeSpan DefaultSettleWindow = TimeSpan.FromMilliseconds(500);

        private readonly IClock _clock;
        private long _lastIssued;
        private long _barrier;
        private long _lastApplied;
        private long _awaiting;
        private DateTime _deadline;
        private bool _complete;

        /// <summary>A ledger timing its settle window on <paramref name="clock"/>.</summary>
        public UndoLedger(IClock clock, TimeSpan settleWindow)
        {
            if (settleWindow < TimeSpan.Zero)
                throw new ArgumentOutOfRangeException(nameof(settleWindow), settleWindow, "must not be negative");
            _clock = clock ?? throw new ArgumentNullException(nameof(clock));
            SettleWindow = settleWindow;
        }

        /// <summary>How long a group stays open after a drag ends or a one-off solve is sent.</summary>
        public TimeSpan SettleWindow { get; }

        /// <summary>How many undos and redos were performed (the generation requests are sent in).</summary>
        public long Generation { get; private set; }

        /// <summary>Whether a group is open, and why.</summary>
        public UndoGroupState State { get; private set; }

        /// <summary>The host's id of the open group (meaningful unless <see cref="State"/> is Idle).</summary>
        public int Group { get; private set; }

        /// <summary>The tag of the newest request issued (0 before the first).</summary>
        public long LastIssued => _lastIssued;

        /// <summary>
        /// A tag for a request about to be sent; the answer carries it back
        /// (<see cref="ProtoRes.Posing.Retargeting.RetargetedPose.RequestTag"/>). Tags increase, so
        /// "sent before the last undo" is "tag at most the newest tag issued before it".
        /// </summary>
        public long IssueRequest() => ++_lastIssued;

        /// <summary>Whether an answer to the request tagged <paramref name="tag"/> must be dropped (sent before the last undo/redo, or untagged).</summary>
        public bool IsStale(long tag) => tag <= _barrier;

        /// <summary>A drag starts in the host's group <paramref name="group"/>. Close a settling group first (<see cref="Close"/>).</summary>
        public void BeginDrag(int group)
        {
            if (State != UndoGroupState.Idle)
                throw new InvalidOperationException($"a drag cannot begin while the group is {State}: close it first");
            State = UndoGroupState.Dragging;
            Group = group;
        }

        /// <summary>
        /// The drag ended: its group settles, waiting up to <see cref="SettleWindow"/> for the
        /// answer to its last request (at once complete if that answer was already applied).
        /// </summary>
        public void EndDrag()
        {
            if (State != UndoGroupState.Dragging)
                return;
            Settle(_lastIssued);
        }

        /// <summary>
        /// A one-off solve tagged <paramref name="tag"/> was sent after a change recorded in the
        /// host's group <paramref name="group"/>: that group settles until its answer (or the
        /// window's end). A second one-off waits for the newer tag. Close a group settling from an
        /// earlier interaction (<see cref="Close"/>) before recording this one's change.
        /// </summary>
        public void BeginOneOff(int group, long tag)
        {
            if (State == UndoGroupState.Dragging)
                return; // the drag's group takes the answer
            // Another group still settling (the host did not close it first) is taken over:
            // its late answer then lands in this newer group, which is the lesser harm.
            Group = group;
            Settle(tag);
        }

        /// <summary>Decides what to do with an answer to the request tagged <paramref name="tag"/>; call only for answers you then handle.</summary>
        public AnswerDecision Accept(long tag)
        {
            if (IsStale(tag))
                return AnswerDecision.DropStale;
            if (tag > _lastApplied)
                _lastApplied = tag;
            switch (State)
            {
                case UndoGroupState.Dragging:
                    return AnswerDecision.ApplyInGroup;
                case UndoGroupState.Settling:
                    if (tag >= _awaiting)
                        _complete = true;
                    return AnswerDecision.ApplyInGroup;
                default:
                    return AnswerDecision.ApplyAsOwnStep;
            }
        }

        /// <summary>
        /// Closes a settling group whose answer arrived or whose window is over; returns whether
        /// it did, with the group to collapse (the host collapses it into one step).
        /// </summary>
        public bool TryCloseDue(out int group)
        {
            if (State == UndoGroupState.Settling && (_complete || _clock.UtcNow >= _deadline))
                return Close(out group);
            group = 0;
            return false;
        }

        /// <summary>Closes a settling group now (before another interaction opens its own); returns whether one was open.</summary>
        public bool Close(out int group)
        {
            group = Group;
            if (State != UndoGroupState.Settling)
                return false;
            State = UndoGroupState.Idle;
            return true;
        }

        /// <summary>
        /// Unity performed an undo or redo: every request sent so far is stale, and the open group
        /// (which the undo just took back, or which belongs to what redo restored) is forgotten,
        /// drag included.
        /// </summary>
        public void UndoRedoPerformed()
        {
            Generation++;
            _barrier = _lastIssued;
            State = UndoGroupState.Idle;
        }

        private void Settle(long awaiting)
        {
            State = UndoGroupState.Settling;
            _awaiting = awaiting;
            _complete = _lastApplied >= awaiting;
            _deadline = _clock.UtcNow + SettleWindow;
        }
    }
}
