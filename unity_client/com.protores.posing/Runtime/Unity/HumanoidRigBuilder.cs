#nullable enable
using System;
using System.Collections.Generic;
using ProtoRes.Posing.RestPose;
using ProtoRes.Posing.Retargeting;
using UnityEngine;
using NVector3 = System.Numerics.Vector3;
using NQuaternion = System.Numerics.Quaternion;

namespace ProtoRes.Posing.Unity
{
    /// <summary>
    /// Builds a <see cref="HumanoidRigBinding"/> from a Humanoid <see cref="Animator"/>: every
    /// humanoid bone the avatar maps (<see cref="Animator.GetBoneTransform"/>), each bone's parent
    /// being its nearest humanoid ancestor, and the rest pose from the avatar's T-pose
    /// (<c>Avatar.humanDescription.skeleton</c>, matched to Transforms by name). Avatars without
    /// that list (made before Unity 2019.1 and not reimported) fall back to the current pose,
    /// with a warning: retargeting then treats whatever pose the character is in as its rest.
    /// </summary>
    public static class HumanoidRigBuilder
    {
        /// <summary>Builds the binding; throws <see cref="InvalidOperationException"/> when the Animator is not a valid Humanoid.</summary>
        public static HumanoidRigBinding Build(Animator animator)
        {
            if (animator == null)
                throw new ArgumentNullException(nameof(animator));
            var avatar = animator.avatar;
            if (avatar == null || !avatar.isValid || !avatar.isHuman)
                throw new InvalidOperationException(
                    $"'{animator.name}' needs a valid Humanoid avatar (Rig tab of the model's import settings: Animation Type = Humanoid)");
            var root = animator.transform;

            // Every humanoid bone the avatar maps, shallowest first, so parents precede children.
            var found = new List<(HumanBodyBones Bone, Transform Transform, int Depth)>();
            foreach (HumanBodyBones bone in Enum.GetValues(typeof(HumanBodyBones)))
            {
                if (bone == HumanBodyBones.LastBone)
                    continue;
                var transform = animator.GetBoneTransform(bone);
                if (transform == null)
                    continue;
                found.Add((bone, transform, DepthBelow(transform, root)));
            }
            found.Sort((a, b) => a.Depth != b.Depth ? a.Depth.CompareTo(b.Depth) : a.Bone.CompareTo(b.Bone));
            if (found.Count == 0 || found[0].Bone != HumanBodyBones.Hips)
                throw new InvalidOperationException($"'{animator.name}': the avatar maps no Hips bone at the top of its humanoid bones");

            var skeleton = avatar.humanDescription.skeleton;
            var restByName = new Dictionary<string, SkeletonBone>(StringComparer.Ordinal);
            if (skeleton != null)
                foreach (var entry in skeleton)
                    if (!restByName.ContainsKey(entry.name))
                        restByName.Add(entry.name, entry);

            var fromAvatar = restByName.Count > 0;
            var missing = new List<string>();
            var count = found.Count;
            var transforms = new Transform[count];
            var bones = new HumanBodyBones[count];
            var names = new string[count];
            var parents = new int[count];
            var restWorld = new NodeTransform[count];
            var indexByTransform = new Dictionary<Transform, int>();
            for (var i = 0; i < count; i++)
            {
                transforms[i] = found[i].Transform;
                bones[i] = found[i].Bone;
                names[i] = found[i].Bone.ToString();
                indexByTransform[transforms[i]] = i;
                restWorld[i] = fromAvatar ? RestInCharacterSpace(transforms[i], root, restByName, missing) : CurrentInCharacterSpace(transforms[i], root);
                parents[i] = -1;
                for (var up = transforms[i].parent; up != null && up != root; up = up.parent)
                {
                    if (indexByTransform.TryGetValue(up, out var parent))
                    {
                        parents[i] = parent;
                        break;
                    }
                }
                if (i > 0 && parents[i] < 0)
                    throw new InvalidOperationException($"'{animator.name}': {names[i]} is not below Hips in the hierarchy");
            }

            var rigBones = new HumanoidBone[count];
            for (var i = 0; i < count; i++)
            {
                var parent = parents[i];
                if (parent < 0)
                {
                    rigBones[i] = new HumanoidBone(names[i], -1, restWorld[i].Position, restWorld[i].Rotation);
                }
                else
                {
                    // Relative to the nearest humanoid ancestor: non-humanoid Transforms in between fold in.
                    var (position, rotation) = RestPoseComposer.Relative(restWorld[parent], restWorld[i]);
                    rigBones[i] = new HumanoidBone(names[i], parent, position, rotation);
                }
            }

            string source;
            if (!fromAvatar)
            {
                source = "the pose at bind time: the avatar has no rest skeleton (humanDescription.skeleton is empty; reimport the model)";
                Debug.LogWarning($"ProtoRes Posing: '{animator.name}' rest pose = {source}", animator);
            }
            else if (missing.Count > 0)
            {
                source = "the avatar's T-pose, except the current pose for " + string.Join(", ", missing)
                         + " (not in humanDescription.skeleton; renamed after import?)";
                Debug.LogWarning($"ProtoRes Posing: '{animator.name}' rest pose = {source}", animator);
            }
            else
            {
                source = "the avatar's T-pose (humanDescription.skeleton)";
            }
            var rig = new HumanoidRig(rigBones);
            return new HumanoidRigBinding(rig, root, transforms, bones, source, fromAvatar && missing.Count == 0);
        }

        private static int DepthBelow(Transform transform, Transform root)
        {
            var depth = 0;
            for (var up = transform; up != null && up != root; up = up.parent)
                depth++;
            return depth;
        }

        // The avatar's rest locals from just below the character root down to the bone, composed.
        private static NodeTransform RestInCharacterSpace(Transform bone, Transform root, Dictionary<string, SkeletonBone> restByName,
            List<string> missing)
        {
            var chain = new List<NodeTransform>();
            for (var up = bone; up != null && up != root; up = up.parent)
            {
                if (restByName.TryGetValue(up.name, out var entry))
                {
                    chain.Add(new NodeTransform(entry.position.AsNumerics(), entry.rotation.AsNumerics(), entry.scale.AsNumerics()));
                }
                else
                {
                    if (up == bone)
                        missing.Add(up.name);
                    chain.Add(new NodeTransform(up.localPosition.AsNumerics(), up.localRotation.AsNumerics(), up.localScale.AsNumerics()));
                }
            }
            chain.Reverse();
            return RestPoseComposer.Compose(chain);
        }

        private static NodeTransform CurrentInCharacterSpace(Transform bone, Transform root)
        {
            return new NodeTransform(root.InverseTransformPoint(bone.position).AsNumerics(),
                NQuaternion.Normalize(NQuaternion.Inverse(root.rotation.AsNumerics()) * bone.rotation.AsNumerics()), NVector3.One);
        }
    }
}
