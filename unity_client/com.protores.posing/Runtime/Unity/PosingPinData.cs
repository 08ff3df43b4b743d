#nullable enable
using System;
using ProtoRes.Posing.Retargeting;
using UnityEngine;

namespace ProtoRes.Posing.Unity
{
    /// <summary>
    /// One pin as the scene stores it (serialized on <see cref="ProtoResPosingRig"/>, so Undo and
    /// prefab overrides cover it). Positions and rotations are in the character's space (the
    /// Animator's transform), so pins move with the character; a <see cref="target"/> Transform,
    /// when set, overrides the stored value each time the rig sends.
    /// </summary>
    [Serializable]
    public sealed class PosingPinData
    {
        /// <summary>The pinned bone.</summary>
        [Tooltip("The pinned humanoid bone.")]
        public HumanBodyBones bone = HumanBodyBones.Hips;

        /// <summary>What the pin holds: the bone's position, its rotation, or the direction it looks in.</summary>
        [Tooltip("Position: where the bone is. Rotation: how it is turned. Look-at: where its local direction points.")]
        public PinKind kind = PinKind.Position;

        /// <summary>Off = kept in the list but not sent.</summary>
        [Tooltip("Unchecked pins stay in the list but are not sent.")]
        public bool enabled = true;

        /// <summary>Optional scene Transform whose position/rotation (or, for look-at, position) is the target.</summary>
        [Tooltip("Optional: follow this Transform instead of the stored value.")]
        public Transform? target;

        /// <summary>Position target, character space (Position pins).</summary>
        public Vector3 position;

        /// <summary>Rotation target, character space (Rotation pins).</summary>
        public Quaternion rotation = Quaternion.identity;

        /// <summary>The point to look at, character space (Look-at pins).</summary>
        public Vector3 lookAtPosition;

        /// <summary>The bone's local axis that should point at <see cref="lookAtPosition"/> (Look-at pins).</summary>
        public Vector3 localDirection = new Vector3(0f, 0f, 1f);

        /// <summary>Looseness slider λ ∈ [0, 1]: 0 = strict; the tolerance is σ = 0.1·λ¹³ (metres or radians).</summary>
        [Range(0f, 1f)]
        [Tooltip("0 = strict. Tolerance σ = 0.1·λ^13: most of the slider stays nearly strict, the top end is loose.")]
        public float looseness;

        /// <summary>Blend weight ∈ [0, 1]; 0 removes the pin from the solve.</summary>
        [Range(0f, 1f)]
        [Tooltip("How much this pin counts against the others; 0 removes it.")]
        public float weight = 1f;

        /// <summary>A copy (the editor keeps drag start values this way).</summary>
        public PosingPinData Clone() => (PosingPinData)MemberwiseClone();
    }
}
