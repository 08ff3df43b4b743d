#nullable enable
using System;

namespace ProtoRes.Posing.Editing
{
    /// <summary>
    /// One state snapshot per IMGUI Layout event, reused by the events that follow it (Repaint,
    /// mouse, keys) until the next Layout. IMGUI requires every event of a pass to draw the same
    /// controls as its Layout; state that pool threads change (connection status, server log)
    /// would otherwise add or drop a control between Layout and Repaint ("Getting control N's
    /// position in a group with only N controls").
    /// </summary>
    /// <typeparam name="T">The immutable snapshot.</typeparam>
    public sealed class LayoutSnapshot<T> where T : class
    {
        private readonly Func<T> _take;
        private T? _current;

        /// <summary>Takes snapshots with <paramref name="take"/>.</summary>
        public LayoutSnapshot(Func<T> take) => _take = take ?? throw new ArgumentNullException(nameof(take));

        /// <summary>How many snapshots were taken.</summary>
        public int Taken { get; private set; }

        /// <summary>
        /// The snapshot for this event: a fresh one on a Layout event (or when none was taken yet),
        /// else the one taken at the last Layout.
        /// </summary>
        public T For(bool isLayoutEvent)
        {
            if (isLayoutEvent || _current == null)
            {
                _current = _take();
                Taken++;
            }
            return _current;
        }
    }
}
