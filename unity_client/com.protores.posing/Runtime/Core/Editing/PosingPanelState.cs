#nullable enable
using System;
using System.Collections.Generic;
using ProtoRes.Posing.Retargeting;
using ProtoRes.Posing.Session;

namespace ProtoRes.Posing.Editing
{
    /// <summary>
    /// What the posing panel and the rig inspector show, frozen at one instant (see
    /// <see cref="LayoutSnapshot{T}"/>): the connection's status, and the pins the newest applied
    /// answer could not reach.
    /// </summary>
    public sealed class PosingPanelState
    {
        private PosingPanelState(PosingConnectionStatus? status, bool connecting, string? connectionError,
            IReadOnlyList<PosingPin> unmetPins)
        {
            Status = status;
            IsConnecting = connecting;
            ConnectionError = connectionError;
            UnmetPins = unmetPins;
        }

        /// <summary>The connection's status, or null when not connected.</summary>
        public PosingConnectionStatus? Status { get; }

        /// <summary>Whether connected (an open connection when the snapshot was taken).</summary>
        public bool IsConnected => Status != null;

        /// <summary>Whether a connection attempt was under way.</summary>
        public bool IsConnecting { get; }

        /// <summary>Why the last connection attempt failed, or null.</summary>
        public string? ConnectionError { get; }

        /// <summary>The strict pins out of reach in the newest applied answer (server's <c>unmet_effectors</c>).</summary>
        public IReadOnlyList<PosingPin> UnmetPins { get; }

        /// <summary>
        /// Takes a snapshot: <paramref name="connection"/>'s status (none when null or disposed), the
        /// rig's connect state and the unmet pins of <paramref name="lastApplied"/> (the pose on screen).
        /// </summary>
        public static PosingPanelState Capture(PosingConnection? connection, bool connecting, string? connectionError,
            RetargetedPose? lastApplied)
        {
            var status = connection != null && !connection.IsDisposed ? connection.Status : null;
            var unmet = lastApplied?.UnmetPins ?? Array.Empty<PosingPin>();
            return new PosingPanelState(status, connecting, connectionError, Copy(unmet));
        }

        /// <summary>Whether the pin of <paramref name="bone"/> (any kind when <paramref name="kind"/> is null) was out of reach.</summary>
        public bool IsUnmet(string bone, PinKind? kind = null)
        {
            foreach (var pin in UnmetPins)
                if (pin.Bone == bone && (kind == null || pin.Kind == kind.Value))
                    return true;
            return false;
        }

        private static IReadOnlyList<PosingPin> Copy(IReadOnlyList<PosingPin> pins)
        {
            var copy = new PosingPin[pins.Count];
            for (var i = 0; i < copy.Length; i++)
                copy[i] = pins[i];
            return copy;
        }
    }
}
