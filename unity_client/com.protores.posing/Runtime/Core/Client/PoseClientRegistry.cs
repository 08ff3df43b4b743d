#nullable enable
using System;
using System.Collections.Generic;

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
        private static readonly object Gate = new object();
        private static readonly HashSet<PoseClient> Live = new HashSet<PoseClient>();

        /// <summary>How many clients are open.</summary>
        public static int Count
        {
            get { lock (Gate) return Live.Count; }
        }

        internal static void Add(PoseClient client)
        {
            lock (Gate)
                Live.Add(client);
        }

        internal static void Remove(PoseClient client)
        {
            lock (Gate)
                Live.Remove(client);
        }

        /// <summary>
        /// Disposes every open client (its sessions and channel); returns how many. One that throws
        /// does not keep the others open: its error goes to <paramref name="onError"/>.
        /// </summary>
        public static int DisposeAll(Action<Exception>? onError = null)
        {
            PoseClient[] all;
            lock (Gate)
            {
                all = new PoseClient[Live.Count];
                Live.CopyTo(all);
                Live.Clear();
            }
            foreach (var client in all)
            {
                try
                {
                    client.Dispose();
                }
                catch (Exception error)
                {
                    onError?.Invoke(error);
                }
            }
            return all.Length;
        }
    }
}
