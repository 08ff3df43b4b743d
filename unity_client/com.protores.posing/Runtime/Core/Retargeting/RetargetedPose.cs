#nullable enable
using System;
using System.Collections.Generic;
using System.Numerics;
using ProtoRes.Posing.Kinematics;

namespace ProtoRes.Posing.Retargeting
{
    /// <summary>
    /// A server pose carried onto a <see cref="HumanoidRig"/>, in Unity's convention and the
    /// character's space. Arrays are indexed like <see cref="HumanoidRig.Bones"/>; write
    /// <see cref="LocalRotations"/> to the bones' <c>localRotation</c> and
    /// <see cref="HipsLocalPosition"/> to the root bone's <c>localPosition</c>. A pose can be
    /// passed back to <see cref="Retargeter.Apply(ProtoRes.Posing.Kinematics.SolvedPose, RetargetedPose)"/>
    /// to be overwritten, so a drag allocates nothing per frame.
    /// </summary>
    public sealed class RetargetedPose
    {
        /// <summary>Each bone's rotation in its parent's frame (<c>L_b</c>).</summary>
        public Quaternion[] LocalRotations { get; }

        /// <summary>Each bone's rotation in the character's space (<c>W_b</c>).</summary>
        public Quaternion[] WorldRotations { get; }

        /// <summary>Each bone's position in the character's space (metres), from the rig's rest offsets.</summary>
        public Vector3[] WorldPositions { get; }

        /// <summary>The index of the bone that follows the server's root (usually "Hips").</summary>
        public int HipsBoneIndex { get; internal set; }

        /// <summary>The hips bone's position in its parent's frame (its <c>localPosition</c>).</summary>
        public Vector3 HipsLocalPosition { get; internal set; }

        /// <summary>The sequence number of the server answer this came from.</summary>
        public ulong Sequence { get; internal set; }

        /// <summary>The server's answer this came from (every wire field: timing, batch, refinement ...); null on a pose never filled.</summary>
        public SolvedPose? Source { get; internal set; }

        /// <summary>Indices (into the request's effectors, i.e. its pins in order) of strict pins out of reach; see <see cref="SolvedPose.UnmetEffectors"/>.</summary>
        public IReadOnlyList<int> UnmetEffectors { get; internal set; } = Array.Empty<int>();

        /// <summary>
        /// The pins of the request that were out of reach (filled by
        /// <see cref="ProtoRes.Posing.Session.PosingConnection"/>, which knows the request's pins; empty otherwise).
        /// </summary>
        public IReadOnlyList<PosingPin> UnmetPins { get; internal set; } = Array.Empty<PosingPin>();

        /// <summary>
        /// The caller's tag of the request this answers (see
        /// <see cref="ProtoRes.Posing.Session.PosingConnection.Send(IReadOnlyList{PosingPin}, int, long)"/>; 0 when untagged):
        /// the editor's <see cref="ProtoRes.Posing.Editing.UndoLedger"/> decides on it.
        /// </summary>
        public long RequestTag { get; internal set; }

        /// <summary>An empty pose for a rig of <paramref name="boneCount"/> bones.</summary>
        public RetargetedPose(int boneCount)
        {
            if (boneCount <= 0)
                throw new ArgumentOutOfRangeException(nameof(boneCount), boneCount, "a pose needs at least one bone");
            LocalRotations = new Quaternion[boneCount];
            WorldRotations = new Quaternion[boneCount];
            WorldPositions = new Vector3[boneCount];
        }

        /// <summary>Number of bones.</summary>
        public int BoneCount => LocalRotations.Length;
    }
}
