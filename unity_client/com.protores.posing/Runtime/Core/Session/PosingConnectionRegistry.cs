#nullable enable
using System;
using System.Collections.Generic;

namespace ProtoRes.Posing.Session
{
    /// <summary>
    /// Every live <see cref="PosingConnection"/>, so one call can close them all. The editor calls
    /// <see cref="DisposeAll"/> before a domain reload, on play-mode changes and on quit: a gRPC
    /// channel (YAHH's native runtime) left open across a domain reload hangs the editor in
    /// "Reloading Domain". Players close theirs on <c>Application.quitting</c> (see
    /// <c>PosingPlayerLifecycle</c>) and in the <c>ProtoResPosingRig</c> component's OnDisable.
    /// Engine-free.
    /// </summary>
    public static class PosingConnectionRegistry
    {
        private static readonly object Gate = new object();
        private static readonly HashSet<PosingConnection> Live = new HashSet<PosingConnection>();

        /// <summary>How many connections are open.</summary>
        public static int Count
        {
            get { lock (Gate) return Live.Count; }
        }

        internal static void Add(PosingConnection connection)
        {
            lock (Gate)
                Live.Add(connection);
        }

        internal static void Remove(PosingConnection connection)
        {
            lock (Gate)
                Live.Remove(connection);
        }

        /// <summary>
        /// Disposes every open connection (each returns within about a second); returns how many.
        /// A connection that throws does not keep the others open: its error goes to <paramref name="onError"/>.
        /// </summary>
        public static int DisposeAll(Action<Exception>? onError = null)
        {
            PosingConnection[] all;
            lock (Gate)
            {
                all = new PosingConnection[Live.Count];
                Live.CopyTo(all);
                Live.Clear();
            }
            foreach (var connection in all)
            {
                try
                {
                    connection.Dispose();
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
