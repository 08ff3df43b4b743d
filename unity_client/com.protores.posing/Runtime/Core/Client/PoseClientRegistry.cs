#nullable enable
using System;
using ProtoRes.Posing.Session;

namespace ProtoRes.Posing.Client
{
    /// <summary>
    /// Every live <see cref="PoseClient"/>: a client joins when it is made and leaves when it is
    /// disposed, so the editor's reload and quit hooks (through
    /// <c>PosingConnectionRegistry.DisposeAll</c>) also close a client a user's own script made and
    /// forgot. Engine-free.
    /// </summary>
    public static class PoseClientRegistry
    {
        private static readonly LiveSet<PoseClient> Live = new LiveSet<PoseClient>();

        /// <summary>How many clients are open.</summary>
        public static int Count => Live.Count;

        internal static void Add(PoseClient client) => Live.Add(client);

        internal static void Remove(PoseClient client) => Live.Remove(client);

        /// <summary>
        /// Disposes every open client (its sessions and channel); returns how many. One that throws
        /// does not keep the others open: its error goes to <paramref name="onError"/>.
        /// </summary>
        public static int DisposeAll(Action<Exception>? onError = null) =>
            Live.CloseAll(client => { client.Dispose(); return true; }, forget: true, onError);
    }
}
