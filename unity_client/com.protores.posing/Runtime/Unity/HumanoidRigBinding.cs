#nullable enable
using System;
using System.Collections.Generic;
using ProtoRes.Posing.Retargeting;
using UnityEngine;
using NVector3 = System.Numerics.Vector3;
using NQuaternion = System.Numerics.Quaternion;

namespace ProtoRes.Posing.Unity
{
    /// <summary>
    /// A <see cref="HumanoidRig"/> (pure data, character space) bound to the scene Transforms it
    /// was built from, so a retargeted pose can be written back. Build with
    /// <see cref="HumanoidRigBuilder.Build"/>; main thread only (it touches Transforms).
    /// </summary>
    public sealed class HumanoidRigBinding
    {
        private readonly Dictionary<HumanBodyBones, int> _indexByBone;

        /// <summary>The rig the core retargets onto (bone names = <see cref="HumanBodyBones"/> names).</summary>
        public HumanoidRig Rig { get; }

        /// <summary>The character root: the Animator's transform, which defines character space.</summary>
        public Transform Root { get; }

        /// <summary>Per rig bone index, its Transform.</summary>
        public IReadOnlyList<Transform> Transforms { get; }

        /// <summary>Per rig bone index, its humanoid bone.</summary>
        public IReadOnlyList<HumanBodyBones> Bones { get; }

        /// <summary>Where the rest pose came from: the avatar's T-pose, or the pose at bind time (with the reason).</summary>
        public string RestPoseSource { get; }

        /// <summary>True when the rest pose is the avatar's (<c>humanDescription.skeleton</c>), the intended case.</summary>
        public bool RestPoseFromAvatar { get; }

        internal HumanoidRigBinding(HumanoidRig rig, Transform root, Transform[] transforms, HumanBodyBones[] bones,
            string restPoseSource, bool restPoseFromAvatar)
        {
            Rig = rig;
            Root = root;
            Transforms = transforms;
            Bones = bones;
            RestPoseSource = restPoseSource;
            RestPoseFromAvatar = restPoseFromAvatar;
            _indexByBone = new Dictionary<HumanBodyBones, int>();
            for (var i = 0; i < bones.Length; i++)
                _indexByBone[bones[i]] = i;
        }

        /// <summary>The rig index of a bone, or -1 when the avatar lacks it.</summary>
        public int IndexOf(HumanBodyBones bone) => _indexByBone.TryGetValue(bone, out var index) ? index : -1;

        /// <summary>The bone's Transform, or null when the avatar lacks it.</summary>
        public Transform? TransformOf(HumanBodyBones bone) => _indexByBone.TryGetValue(bone, out var index) ? Transforms[index] : null;

        /// <summary>A scene point in character space.</summary>
        public Vector3 SceneToCharacter(Vector3 scenePoint) => Root.InverseTransformPoint(scenePoint);

        /// <summary>A character-space point in the scene.</summary>
        public Vector3 CharacterToScene(Vector3 characterPoint) => Root.TransformPoint(characterPoint);

        /// <summary>A scene rotation in character space.</summary>
        public Quaternion SceneToCharacter(Quaternion sceneRotation) =>
            (NQuaternion.Inverse(Root.rotation.AsNumerics()) * sceneRotation.AsNumerics()).AsUnity();

        /// <summary>A character-space rotation in the scene.</summary>
        public Quaternion CharacterToScene(Quaternion characterRotation) =>
            (Root.rotation.AsNumerics() * characterRotation.AsNumerics()).AsUnity();

        /// <summary>
        /// Writes a retargeted pose: the world rotation of each bone a server joint drives
        /// (<paramref name="driven"/>; null = every bone) from the pose's character-space rotations,
        /// parents first, then the hips' position. Bones no joint drives (fingers, eyes, toes,
        /// shoulders, UpperChest with the default map) are left as they are, so hand-posed fingers
        /// survive a solve; world rotations make the driven bones right whatever those in between
        /// hold. Record the Transforms for Undo first (<see cref="Transforms"/>).
        /// </summary>
        public void Apply(RetargetedPose pose, IReadOnlyList<bool>? driven = null)
        {
            var world = pose.WorldRotations;
            if (world.Length != Transforms.Count)
                throw new ArgumentException($"the pose has {world.Length} bone rotations, the rig {Transforms.Count}", nameof(pose));
            var rootRotation = Root.rotation.AsNumerics();
            for (var i = 0; i < Transforms.Count; i++)
                if (driven == null || driven[i] || i == pose.HipsBoneIndex)
                    Transforms[i].rotation = NQuaternion.Normalize(rootRotation * world[i]).AsUnity();
            // The hips bone has no humanoid parent, so its "local" position is in character space.
            Transforms[pose.HipsBoneIndex].position = Root.TransformPoint(pose.HipsLocalPosition.AsUnity());
        }

        /// <summary>The bone's current position in character space.</summary>
        public NVector3 CurrentPosition(int index) => SceneToCharacter(Transforms[index].position).AsNumerics();

        /// <summary>The bone's current rotation in character space.</summary>
        public NQuaternion CurrentRotation(int index) => SceneToCharacter(Transforms[index].rotation).AsNumerics();
    }
}
