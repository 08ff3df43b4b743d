#nullable enable
namespace ProtoRes.Posing.Editing
{
    /// <summary>Whether the editor's posing undo group is open, and why (see <see cref="UndoLedger"/>).</summary>
    public enum UndoGroupState
    {
        /// <summary>No group is open: an answer now becomes its own undo step.</summary>
        Idle,

        /// <summary>A handle is being dragged: every pin change and answer joins the drag's group.</summary>
        Dragging,

        /// <summary>
        /// After a drag or a one-off solve: the group stays open a short time for the answer to
        /// the last request, then closes (collapsed into one step).
        /// </summary>
        Settling,
    }
}
