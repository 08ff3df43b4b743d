#nullable enable
using System.Collections.Generic;
using UnityEngine;

namespace ProtoRes.Posing.Tests
{
    /// <summary>
    /// A humanoid character made in code, without any imported asset: a Transform hierarchy in a
    /// T-pose (about 1.7 m, facing +Z, Y up) and a Humanoid Avatar built for it with
    /// <see cref="AvatarBuilder.BuildHumanAvatar"/>, on an Animator. It has every bone the
    /// default CMU joint map drives (hips, spine, chest, neck, head, arms, legs, feet; toes as
    /// points), plus shoulders.
    /// </summary>
    /// <remarks>
    /// Unity builds Humanoid avatars at run time from a description like this one (no imported
    /// model needed). If it refuses this one (it checks the hierarchy and the T-pose),
    /// <see cref="Problem"/> says so and the tests are ignored with that reason: nobody has yet
    /// run them in Unity to know.
    /// </remarks>
    internal sealed class SyntheticHumanoid
    {
        // (bone, parent bone or null for the character root, position in the parent, metres).
        private static readonly (HumanBodyBones Bone, HumanBodyBones? Parent, Vector3 Local)[] Layout =
        {
            (HumanBodyBones.Hips, null, new Vector3(0f, 0.95f, 0f)),
            (HumanBodyBones.Spine, HumanBodyBones.Hips, new Vector3(0f, 0.10f, 0f)),
            (HumanBodyBones.Chest, HumanBodyBones.Spine, new Vector3(0f, 0.20f, 0f)),
            (HumanBodyBones.Neck, HumanBodyBones.Chest, new Vector3(0f, 0.22f, 0f)),
            (HumanBodyBones.Head, HumanBodyBones.Neck, new Vector3(0f, 0.10f, 0f)),
            (HumanBodyBones.LeftShoulder, HumanBodyBones.Chest, new Vector3(-0.04f, 0.18f, 0f)),
            (HumanBodyBones.LeftUpperArm, HumanBodyBones.LeftShoulder, new Vector3(-0.13f, 0f, 0f)),
            (HumanBodyBones.LeftLowerArm, HumanBodyBones.LeftUpperArm, new Vector3(-0.28f, 0f, 0f)),
            (HumanBodyBones.LeftHand, HumanBodyBones.LeftLowerArm, new Vector3(-0.26f, 0f, 0f)),
            (HumanBodyBones.RightShoulder, HumanBodyBones.Chest, new Vector3(0.04f, 0.18f, 0f)),
            (HumanBodyBones.RightUpperArm, HumanBodyBones.RightShoulder, new Vector3(0.13f, 0f, 0f)),
            (HumanBodyBones.RightLowerArm, HumanBodyBones.RightUpperArm, new Vector3(0.28f, 0f, 0f)),
            (HumanBodyBones.RightHand, HumanBodyBones.RightLowerArm, new Vector3(0.26f, 0f, 0f)),
            (HumanBodyBones.LeftUpperLeg, HumanBodyBones.Hips, new Vector3(-0.09f, -0.05f, 0f)),
            (HumanBodyBones.LeftLowerLeg, HumanBodyBones.LeftUpperLeg, new Vector3(0f, -0.42f, 0f)),
            (HumanBodyBones.LeftFoot, HumanBodyBones.LeftLowerLeg, new Vector3(0f, -0.40f, 0f)),
            (HumanBodyBones.LeftToes, HumanBodyBones.LeftFoot, new Vector3(0f, -0.06f, 0.13f)),
            (HumanBodyBones.RightUpperLeg, HumanBodyBones.Hips, new Vector3(0.09f, -0.05f, 0f)),
            (HumanBodyBones.RightLowerLeg, HumanBodyBones.RightUpperLeg, new Vector3(0f, -0.42f, 0f)),
            (HumanBodyBones.RightFoot, HumanBodyBones.RightLowerLeg, new Vector3(0f, -0.40f, 0f)),
            (HumanBodyBones.RightToes, HumanBodyBones.RightFoot, new Vector3(0f, -0.06f, 0.13f)),
        };

        private SyntheticHumanoid(GameObject root, Avatar? avatar, string? problem)
        {
            Root = root;
            Avatar = avatar;
            Problem = problem;
        }

        /// <summary>The character (with its Animator); destroy it with <see cref="Destroy"/>.</summary>
        public GameObject Root { get; }

        /// <summary>The avatar built for it (not a scene object: destroyed separately), or null.</summary>
        public Avatar? Avatar { get; }

        /// <summary>Why the character has no valid Humanoid avatar, or null when it has one.</summary>
        public string? Problem { get; }

        /// <summary>Builds the hierarchy and its avatar.</summary>
        public static SyntheticHumanoid Create(string name)
        {
            var root = new GameObject(name);
            var transforms = new Dictionary<HumanBodyBones, Transform>();
            var human = new List<HumanBone>();
            var skeleton = new List<SkeletonBone> { RestOf(root.transform) };
            foreach (var (bone, parent, local) in Layout)
            {
                var node = new GameObject(bone.ToString()).transform;
                node.SetParent(parent.HasValue ? transforms[parent.Value] : root.transform, false);
                node.localPosition = local;
                node.localRotation = Quaternion.identity;
                transforms[bone] = node;
                // HumanTrait.BoneName is indexed like HumanBodyBones.
                human.Add(new HumanBone
                {
                    boneName = node.name,
                    humanName = HumanTrait.BoneName[(int)bone],
                    limit = new HumanLimit { useDefaultValues = true },
                });
                skeleton.Add(RestOf(node));
            }
            var description = new HumanDescription
            {
                human = human.ToArray(),
                skeleton = skeleton.ToArray(),
                // Unity's defaults for an imported model.
                upperArmTwist = 0.5f,
                lowerArmTwist = 0.5f,
                upperLegTwist = 0.5f,
                lowerLegTwist = 0.5f,
                armStretch = 0.05f,
                legStretch = 0.05f,
                feetSpacing = 0f,
                hasTranslationDoF = false,
            };
            var avatar = AvatarBuilder.BuildHumanAvatar(root, description);
            string? problem = null;
            if (avatar == null)
                problem = "AvatarBuilder.BuildHumanAvatar returned no avatar for the synthetic humanoid";
            else if (!avatar.isValid || !avatar.isHuman)
                problem = "Unity built no valid Humanoid avatar for the synthetic humanoid (isValid " + avatar.isValid + ", isHuman " + avatar.isHuman + ")";
            var animator = root.AddComponent<Animator>();
            if (problem == null && avatar != null)
            {
                animator.avatar = avatar;
                animator.Rebind();
            }
            return new SyntheticHumanoid(root, avatar, problem);
        }

        /// <summary>Destroys the character and its avatar.</summary>
        public void Destroy()
        {
            if (Root != null)
                Object.DestroyImmediate(Root);
            if (Avatar != null)
                Object.DestroyImmediate(Avatar);
        }

        private static SkeletonBone RestOf(Transform transform) => new SkeletonBone
        {
            name = transform.name,
            position = transform.localPosition,
            rotation = transform.localRotation,
            scale = transform.localScale,
        };
    }
}
