#nullable enable
using System;
using ProtoRes.Posing.Client;

namespace ProtoRes.Posing.Session
{
    /// <summary>
    /// Every live <see cref="PosingConnectionOwner"/> and <see cref="PosingConnection"/>, so one call
    /// can close every channel the package opened, a bare <see cref="PoseClient"/> made by a user's
    /// own script included (see <see cref="PoseClientRegistry"/>). The editor calls
    /// <see cref="DisposeAll"/> before a domain reload, on play-mode changes and on quit: a gRPC
    /// channel (YAHH's native runtime) left open across a domain reload hangs the editor in
    /// "Reloading Domain". Players close theirs on <c>Application.quitting</c> (see
    /// <c>PosingPlayerLifecycle</c>) and in the <c>ProtoResPosingRig</c> component's OnDisable.
    /// Engine-free.
    /// </summary>
    public static class PosingConnectionRegistry
    {
        private static readonly LiveSet<PosingConnection> Live = new LiveSet<PosingConnection>();
        private static readonly LiveSet<PosingConnectionOwner> Owners = new LiveSet<PosingConnectionOwner>();

        /// <summary>How many connections are open.</summary>
        public static int Count => Live.Count;

        internal static void Add(PosingConnection connection) => Live.Add(connection);

        internal static void Remove(PosingConnection connection) => Live.Remove(connection);

        internal static void AddOwner(PosingConnectionOwner owner) => Owners.Add(owner);

        internal static void RemoveOwner(PosingConnectionOwner owner) => Owners.Remove(owner);

        /// <summary>
        /// Closes every channel: disconnects every owner (cancelling its attempt in flight, which
        /// then disposes what it made; the owner can connect again later), disposes every open
        /// connection (each returns within about a second), then every other
        /// <see cref="PoseClient"/> (<see cref="PoseClientRegistry.DisposeAll"/>). Returns how many
        /// connections and bare clients it closed. One that throws does not keep the others open:
        /// its error goes to <paramref name="onError"/>.
        /// </summary>
        public static int DisposeAll(Action<Exception>? onError = null)
        {
            // Owners stay registered: each can connect again later.
            var closed = Owners.CloseAll(owner => owner.Close(), forget: false, onError);
            closed += Live.CloseAll(connection => { connection.Dispose(); return true; }, forget: true, onError);
            return closed + PoseClientRegistry.DisposeAll(onError);
        }
    }
}
