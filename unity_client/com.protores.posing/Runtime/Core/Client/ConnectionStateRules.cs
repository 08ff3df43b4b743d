#nullable enable

namespace ProtoRes.Posing.Client
{
    /// <summary>Which <see cref="ConnectionState"/> changes a <see cref="DragSession"/> makes.</summary>
    internal static class ConnectionStateRules
    {
        /// <summary>
        /// True when a session in <paramref name="from"/> moves to <paramref name="to"/>: never out of
        /// <see cref="ConnectionState.Failed"/>, never out of <see cref="ConnectionState.Closed"/>,
        /// and once disposed only to Closed. Staying in the same state is no change.
        /// </summary>
        public static bool Moves(ConnectionState from, ConnectionState to, bool disposed)
        {
            if (from == to || from == ConnectionState.Failed || from == ConnectionState.Closed)
                return false;
            return !disposed || to == ConnectionState.Closed;
        }
    }
}
