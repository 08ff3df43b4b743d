#nullable enable
using System;
using System.Collections.Generic;
using System.Numerics;

namespace ProtoRes.Posing.Retargeting
{
    /// <summary>
    /// A character's bones in their rest pose (the T-pose of
    /// <c>Avatar.humanDescription.skeleton</c> in Unity), in Unity's convention and the
    /// character's space. Bones are listed parents first. Rest world frames are computed
    /// once: <c>R0_b = R0_parent · L0_b</c>, <c>P0_b = P0_parent + R0_parent · p0_b</c>.
    /// </summary>
    public sealed class HumanoidRig
    {
        private readonly Dictionary<string, int> _indexByName;
        private readonly HumanoidBone[] _bones;
        private readonly Quaternion[] _restWorldRotations;
        private readonly Vector3[] _restWorldPositions;

        /// <summary>The bones, parents before children.</summary>
        public IReadOnlyList<HumanoidBone> Bones => _bones;

        /// <summary>Number of bones.</summary>
        public int BoneCount => _bones.Length;

        /// <summary>Each bone's rest rotation in the character's space (<c>R0_b</c>).</summary>
        public IReadOnlyList<Quaternion> RestWorldRotations => _restWorldRotations;

        /// <summary>Each bone's rest position in the character's space (metres).</summary>
        public IReadOnlyList<Vector3> RestWorldPositions => _restWorldPositions;

        /// <summary>
        /// Checks the bones (names unique and non-empty, parents before children, finite
        /// values, non-zero rotations) and computes their rest world frames.
        /// </summary>
        public HumanoidRig(IReadOnlyList<HumanoidBone> bones)
        {
            if (bones.Count == 0)
                throw new ArgumentException("a rig needs at least one bone", nameof(bones));
            _bones = new HumanoidBone[bones.Count];
            _indexByName = new Dictionary<string, int>(StringComparer.Ordinal);
            _restWorldRotations = new Quaternion[bones.Count];
            _restWorldPositions = new Vector3[bones.Count];
            for (var b = 0; b < bones.Count; b++)
            {
                var bone = bones[b] ?? throw new ArgumentException($"bone {b} is null", nameof(bones));
                if (string.IsNullOrEmpty(bone.Name))
                    throw new ArgumentException($"bone {b} has no name", nameof(bones));
                if (_indexByName.ContainsKey(bone.Name))
                    throw new ArgumentException($"bone name '{bone.Name}' appears twice", nameof(bones));
                if (bone.ParentIndex < -1 || bone.ParentIndex >= b)
                    throw new ArgumentException(
                        $"bone {b} ('{bone.Name}') has parent {bone.ParentIndex}: parents must be listed before their children (-1 for none)",
                        nameof(bones));
                var rotation = bone.RestLocalRotation;
                var lengthSquared = rotation.LengthSquared();
                if (!(lengthSquared > 0f) || float.IsInfinity(lengthSquared) || !IsFinite(bone.RestLocalPosition))
                    throw new ArgumentException(
                        $"bone '{bone.Name}' has a zero or non-finite rest rotation {rotation} or position {bone.RestLocalPosition}",
                        nameof(bones));
                _bones[b] = bone;
                _indexByName.Add(bone.Name, b);
                if (bone.ParentIndex < 0)
                {
                    _restWorldRotations[b] = rotation;
                    _restWorldPositions[b] = bone.RestLocalPosition;
                }
                else
                {
                    var parentRotation = _restWorldRotations[bone.ParentIndex];
                    _restWorldRotations[b] = Quaternion.Normalize(parentRotation * rotation);
                    _restWorldPositions[b] = _restWorldPositions[bone.ParentIndex] + Vector3.Transform(bone.RestLocalPosition, parentRotation);
                }
            }
        }

        /// <summary>The index of a bone by name, or -1.</summary>
        public int IndexOf(string boneName) => _indexByName.TryGetValue(boneName, out var index) ? index : -1;

        /// <summary>Whether <paramref name="ancestor"/> is <paramref name="bone"/> itself or above it.</summary>
        public bool IsSelfOrAncestor(int ancestor, int bone)
        {
            for (var b = bone; b >= 0; b = _bones[b].ParentIndex)
                if (b == ancestor)
                    return true;
            return false;
        }

        /// <summary>
        /// The rest vector from bone <paramref name="ancestor"/> to bone <paramref name="descendant"/>
        /// in the character's space, summed along the chain between them (more precise than the
        /// difference of two world positions far from the origin). Throws unless
        /// <paramref name="ancestor"/> is above <paramref name="descendant"/> or the same bone.
        /// </summary>
        public Vector3 RestVectorBetween(int ancestor, int descendant)
        {
            var sum = Vector3.Zero;
            for (var b = descendant; b != ancestor; b = _bones[b].ParentIndex)
            {
                if (b < 0)
                    throw new ArgumentException($"bone {ancestor} is not above bone {descendant}");
                var parent = _bones[b].ParentIndex;
                sum += parent >= 0 ? Vector3.Transform(_bones[b].RestLocalPosition, _restWorldRotations[parent]) : _bones[b].RestLocalPosition;
            }
            return sum;
        }

        /// <summary>
        /// The rest height of "Hips" above the mean of "LeftFoot" and "RightFoot" (the ankles),
        /// in metres: the rig's size for scaling the server's poses. Throws when a bone is missing.
        /// </summary>
        public float HipHeightAboveFeet => HeightAbove(IndexOrThrow("Hips"), IndexOrThrow("LeftFoot"), IndexOrThrow("RightFoot"));

        /// <summary>The rest height of bone <paramref name="top"/> above the mean of two other bones' (metres).</summary>
        public float HeightAbove(int top, int left, int right) =>
            _restWorldPositions[top].Y - 0.5f * (_restWorldPositions[left].Y + _restWorldPositions[right].Y);

        private int IndexOrThrow(string name)
        {
            var index = IndexOf(name);
            if (index < 0)
                throw new InvalidOperationException($"the rig has no '{name}' bone");
            return index;
        }

        private static bool IsFinite(Vector3 v) =>
            !float.IsNaN(v.X) && !float.IsInfinity(v.X) && !float.IsNaN(v.Y) && !float.IsInfinity(v.Y) &&
            !float.IsNaN(v.Z) && !float.IsInfinity(v.Z);
    }
}
