#nullable enable
using System.Numerics;

namespace ProtoRes.Posing.Retargeting
{
    /// <summary>
    /// One bone of a <see cref="HumanoidRig"/> in its rest pose (Unity convention: left-handed,
    /// Y up, metres; quaternions (x, y, z, w)), relative to its parent bone, or to the
    /// character's space for a bone without a parent. Scale is taken as one.
    /// </summary>
    public sealed class HumanoidBone
    {
        /// <summary>
        /// The bone's name: a Unity <c>HumanBodyBones</c> enum name ("Hips", "Spine",
        /// "LeftUpperArm", ...) for a humanoid bone, or any other unique name for an extra
        /// bone (a twist bone, an armature root).
        /// </summary>
        public string Name { get; }

        /// <summary>Index of the parent bone in the rig, or -1.</summary>
        public int ParentIndex { get; }

        /// <summary>Rest position in the parent's frame (the transform's <c>localPosition</c>).</summary>
        public Vector3 RestLocalPosition { get; }

        /// <summary>Rest rotation in the parent's frame (the transform's <c>localRotation</c>), unit.</summary>
        public Quaternion RestLocalRotation { get; }

        /// <summary>A bone; <paramref name="restLocalRotation"/> is normalised.</summary>
        public HumanoidBone(string name, int parentIndex, Vector3 restLocalPosition, Quaternion restLocalRotation)
        {
            Name = name;
            ParentIndex = parentIndex;
            RestLocalPosition = restLocalPosition;
            var lengthSquared = restLocalRotation.LengthSquared();
            RestLocalRotation = lengthSquared > 0f && !float.IsInfinity(lengthSquared)
                ? Quaternion.Normalize(restLocalRotation)
                : restLocalRotation; // HumanoidRig rejects it with the bone's name
        }

        /// <inheritdoc />
        public override string ToString() => $"{Name} (parent {ParentIndex})";
    }
}
