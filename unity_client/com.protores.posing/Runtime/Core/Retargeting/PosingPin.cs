#nullable enable
using System.Numerics;

namespace ProtoRes.Posing.Retargeting
{
    /// <summary>
    /// One constraint the user puts on the character, in Unity's convention and the
    /// character's space (left-handed, Y up, the Animator's local frame, metres).
    /// <see cref="Retargeter.ToServer"/> turns it into a server effector. Settable, because
    /// the editor tool moves targets while dragging.
    /// </summary>
    public sealed class PosingPin
    {
        /// <summary>The rig bone's name (a <c>HumanBodyBones</c> name such as "LeftHand", or an extra bone's).</summary>
        public string Bone { get; set; }

        /// <summary>What the pin holds.</summary>
        public PinKind Kind { get; set; }

        /// <summary>Position: the bone's target position. LookAt: the point to look at.</summary>
        public Vector3 Target { get; set; }

        /// <summary>Rotation: the bone's target rotation in the character's space.</summary>
        public Quaternion Rotation { get; set; } = Quaternion.Identity;

        /// <summary>LookAt: the direction, in the bone's local frame, that should point at <see cref="Target"/>.</summary>
        public Vector3 LocalDirection { get; set; } = Vector3.UnitZ;

        /// <summary>The looseness slider λ ∈ [0, 1]; 0 = strict (see <c>ToleranceCurve</c>).</summary>
        public float Looseness { get; set; }

        /// <summary>Blend weight ∈ [0, 1]; 0 leaves the pin out of the solve.</summary>
        public float Weight { get; set; } = 1f;

        /// <summary>A pin of the given kind on a bone; set the target members that kind uses.</summary>
        public PosingPin(string bone, PinKind kind)
        {
            Bone = bone;
            Kind = kind;
        }

        /// <summary>A position pin.</summary>
        public static PosingPin ForPosition(string bone, Vector3 target, float looseness = 0f, float weight = 1f) =>
            new PosingPin(bone, PinKind.Position) { Target = target, Looseness = looseness, Weight = weight };

        /// <summary>A rotation pin.</summary>
        public static PosingPin ForRotation(string bone, Quaternion rotation, float looseness = 0f, float weight = 1f) =>
            new PosingPin(bone, PinKind.Rotation) { Rotation = rotation, Looseness = looseness, Weight = weight };

        /// <summary>A look-at pin: the bone's <paramref name="localDirection"/> points at <paramref name="target"/>.</summary>
        public static PosingPin ForLookAt(string bone, Vector3 target, Vector3 localDirection, float looseness = 0f, float weight = 1f) =>
            new PosingPin(bone, PinKind.LookAt)
            {
                Target = target, LocalDirection = localDirection, Looseness = looseness, Weight = weight,
            };

        /// <inheritdoc />
        public override string ToString() => $"{Kind} pin on {Bone}";
    }
}
