#nullable enable
namespace ProtoRes.Posing.Editing
{
    /// <summary>What the editor does with an answer (<see cref="UndoLedger.Accept"/>).</summary>
    public enum AnswerDecision
    {
        /// <summary>Apply it inside the open group (<see cref="UndoLedger.Group"/>), collapsing onto it.</summary>
        ApplyInGroup,

        /// <summary>No group is open (the answer came after the settle window): apply it as an undo step of its own.</summary>
        ApplyAsOwnStep,

        /// <summary>
        /// Drop it: its request was sent before the last undo or redo (or untagged), so applying it
        /// would re-pose the character the user just restored and clear the redo stack.
        /// </summary>
        DropStale,
    }
}
