// The editor's undo decisions (Runtime/Core/Editing/UndoLedger.cs), with a fake clock and
// integer "undo groups" standing in for Unity's.
using System;
using ProtoRes.Posing.Editing;
using Xunit;

namespace ProtoRes.Posing.Tests.Editing
{
    public class UndoLedgerTests
    {
        private static readonly TimeSpan Window = TimeSpan.FromMilliseconds(500);
        private readonly SteppingClock _clock = new SteppingClock();

        private UndoLedger NewLedger() => new UndoLedger(_clock, Window);

        [Fact]
        public void ADragIsOneGroupThatClosesWhenTheAnswerToItsLastRequestIsApplied()
        {
            var ledger = NewLedger();
            ledger.BeginDrag(7);
            var first = ledger.IssueRequest();
            var last = ledger.IssueRequest();
            Assert.Equal(AnswerDecision.ApplyInGroup, ledger.Accept(first));
            ledger.EndDrag();
            Assert.Equal(UndoGroupState.Settling, ledger.State);
            Assert.False(ledger.TryCloseDue(out _), "the last answer has not come yet");
            _clock.Advance(TimeSpan.FromMilliseconds(100));
            Assert.Equal(AnswerDecision.ApplyInGroup, ledger.Accept(last));
            Assert.True(ledger.TryCloseDue(out var group));
            Assert.Equal(7, group);
            Assert.Equal(UndoGroupState.Idle, ledger.State);
        }

        [Fact]
        public void ADragWhoseLastAnswerCameBeforeMouseUpClosesAtOnce()
        {
            var ledger = NewLedger();
            ledger.BeginDrag(3);
            Assert.Equal(AnswerDecision.ApplyInGroup, ledger.Accept(ledger.IssueRequest()));
            ledger.EndDrag();
            Assert.True(ledger.TryCloseDue(out var group));
            Assert.Equal(3, group);
        }

        [Fact]
        public void AOneOffSolveDoesNotWaitItsAnswerJoinsTheClicksGroupWithinTheWindow()
        {
            var ledger = NewLedger();
            var tag = ledger.IssueRequest();
            ledger.BeginOneOff(12, tag); // returns at once: nothing blocks
            Assert.Equal(UndoGroupState.Settling, ledger.State);
            _clock.Advance(TimeSpan.FromMilliseconds(400));
            Assert.False(ledger.TryCloseDue(out _));
            Assert.Equal(AnswerDecision.ApplyInGroup, ledger.Accept(tag));
            Assert.True(ledger.TryCloseDue(out var group));
            Assert.Equal(12, group);
        }

        [Fact]
        public void AfterTheWindowTheGroupClosesAndALateAnswerIsItsOwnStep()
        {
            var ledger = NewLedger();
            var tag = ledger.IssueRequest();
            ledger.BeginOneOff(12, tag);
            _clock.Advance(Window);
            Assert.True(ledger.TryCloseDue(out var group));
            Assert.Equal(12, group);
            Assert.Equal(AnswerDecision.ApplyAsOwnStep, ledger.Accept(tag));
        }

        [Fact]
        public void AnAnswerToARequestSentBeforeAnUndoIsDropped()
        {
            var ledger = NewLedger();
            var before = ledger.IssueRequest();
            ledger.BeginOneOff(4, before);
            ledger.UndoRedoPerformed();
            Assert.Equal(1, ledger.Generation);
            Assert.Equal(UndoGroupState.Idle, ledger.State);
            Assert.Equal(AnswerDecision.DropStale, ledger.Accept(before));
            Assert.False(ledger.TryCloseDue(out _), "the undo took the group back: nothing to collapse");

            var after = ledger.IssueRequest();
            ledger.BeginOneOff(5, after);
            Assert.Equal(AnswerDecision.ApplyInGroup, ledger.Accept(after));
            // A still older answer stays dropped after newer ones.
            Assert.Equal(AnswerDecision.DropStale, ledger.Accept(before));
        }

        [Fact]
        public void AnUndoDuringADragForgetsTheDragAndItsAnswers()
        {
            var ledger = NewLedger();
            ledger.BeginDrag(9);
            var sent = ledger.IssueRequest();
            ledger.UndoRedoPerformed();
            Assert.Equal(UndoGroupState.Idle, ledger.State);
            Assert.Equal(AnswerDecision.DropStale, ledger.Accept(sent));
            ledger.EndDrag(); // the tool ending its drag afterwards changes nothing
            Assert.Equal(UndoGroupState.Idle, ledger.State);
        }

        [Fact]
        public void UntaggedAnswersAreNeverApplied()
        {
            var ledger = NewLedger();
            ledger.BeginDrag(1);
            Assert.Equal(AnswerDecision.DropStale, ledger.Accept(0));
        }

        [Fact]
        public void ClosingASettlingGroupBeforeTheNextEditHandsItBackOnce()
        {
            var ledger = NewLedger();
            ledger.BeginOneOff(20, ledger.IssueRequest());
            Assert.True(ledger.Close(out var group));
            Assert.Equal(20, group);
            Assert.False(ledger.Close(out _));
            ledger.BeginDrag(21); // now allowed
            Assert.Equal(21, ledger.Group);
        }

        [Fact]
        public void ADragCannotBeginOverASettlingGroup()
        {
            var ledger = NewLedger();
            ledger.BeginOneOff(20, ledger.IssueRequest());
            Assert.Throws<InvalidOperationException>(() => ledger.BeginDrag(21));
        }

        [Fact]
        public void AOneOffDuringADragLeavesTheDragAlone()
        {
            var ledger = NewLedger();
            ledger.BeginDrag(2);
            ledger.BeginOneOff(30, ledger.IssueRequest());
            Assert.Equal(UndoGroupState.Dragging, ledger.State);
            Assert.Equal(2, ledger.Group);
        }

        [Fact]
        public void ASecondOneOffInTheSameGroupWaitsForTheNewerAnswer()
        {
            var ledger = NewLedger();
            var first = ledger.IssueRequest();
            ledger.BeginOneOff(8, first);
            var second = ledger.IssueRequest();
            ledger.BeginOneOff(8, second);
            Assert.Equal(AnswerDecision.ApplyInGroup, ledger.Accept(first));
            Assert.False(ledger.TryCloseDue(out _));
            Assert.Equal(AnswerDecision.ApplyInGroup, ledger.Accept(second));
            Assert.True(ledger.TryCloseDue(out _));
        }

        [Fact]
        public void ANegativeWindowIsRefused()
        {
            Assert.Throws<ArgumentOutOfRangeException>(() => new UndoLedger(_clock, TimeSpan.FromMilliseconds(-1)));
            Assert.Throws<ArgumentNullException>(() => new UndoLedger(null!, Window));
        }
    }
}
