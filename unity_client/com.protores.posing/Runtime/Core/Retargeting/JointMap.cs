#nullable enable
using System;
using System.Collections.Generic;
using System.Linq;
using System.Text;
using ProtoRes.Posing.Kinematics;

namespace ProtoRes.Posing.Retargeting
{
    /// <summary>
    /// Which rig bone follows which server joint. Two kinds of entry:
    /// <list type="bullet">
    /// <item><b>Bone entries</b> (<see cref="Map"/>): the bone takes the joint's world rotation
    /// (rest-delta transfer) and pins on the bone become effectors on the joint (position,
    /// rotation, look-at). The server's root joint must have one; its bone carries the position.</item>
    /// <item><b>Point entries</b> (<see cref="MapPoint"/>): position-only. The bone is never
    /// driven by the joint (it keeps its rest local rotation), but a position pin on it becomes
    /// a position effector on the joint. Meant for the server's toe tips: the default maps
    /// lToe/rToe to LeftToes/RightToes. Unity's toe bone sits at the ball of the foot and the
    /// server's toe joint at the tip, so such a pin moves the tip to where the user put the
    /// ball: a few centimetres off, good enough to plant a foot's front. A point entry whose
    /// bone the rig lacks is ignored (toes are optional in a Humanoid avatar).</item>
    /// </list>
    /// Names are case-sensitive. A joint has at most one entry; a bone is the target of at most one.
    /// </summary>
    public sealed class JointMap
    {
        private readonly Dictionary<string, string> _bones = new Dictionary<string, string>(StringComparer.Ordinal);
        private readonly Dictionary<string, string> _points = new Dictionary<string, string>(StringComparer.Ordinal);

        /// <summary>Bone entries: server joint name → bone name.</summary>
        public IReadOnlyDictionary<string, string> Bones => _bones;

        /// <summary>Point (position-only) entries: server joint name → bone name.</summary>
        public IReadOnlyDictionary<string, string> Points => _points;

        /// <summary>An empty map.</summary>
        public JointMap()
        {
        }

        /// <summary>
        /// The map from the shipped model's CMU skeleton to Unity's Humanoid bones (a new,
        /// independent copy each time, free to edit): hip→Hips, abdomen→Spine, chest→Chest,
        /// neck→Neck, head→Head, l/rShldr→Left/RightUpperArm, l/rForeArm→Left/RightLowerArm,
        /// l/rHand→Left/RightHand, l/rThigh→Left/RightUpperLeg, l/rShin→Left/RightLowerLeg,
        /// l/rFoot→Left/RightFoot; points lToe→LeftToes, rToe→RightToes. Humanoid bones the CMU
        /// rig lacks (UpperChest, shoulders, eyes, jaw, fingers) keep their rest local rotation.
        /// </summary>
        public static JointMap CmuDefault
        {
            get
            {
                var map = new JointMap();
                map.Map("hip", "Hips");
                map.Map("abdomen", "Spine");
                map.Map("chest", "Chest");
                map.Map("neck", "Neck");
                map.Map("head", "Head");
                foreach (var (prefix, side) in new[] { ("l", "Left"), ("r", "Right") })
                {
                    map.Map(prefix + "Shldr", side + "UpperArm");
                    map.Map(prefix + "ForeArm", side + "LowerArm");
                    map.Map(prefix + "Hand", side + "Hand");
                    map.Map(prefix + "Thigh", side + "UpperLeg");
                    map.Map(prefix + "Shin", side + "LowerLeg");
                    map.Map(prefix + "Foot", side + "Foot");
                    map.MapPoint(prefix + "Toe", side + "Toes");
                }
                return map;
            }
        }

        /// <summary>Makes <paramref name="bone"/> follow <paramref name="joint"/> (replacing the joint's entry, if any).</summary>
        public JointMap Map(string joint, string bone)
        {
            CheckNames(joint, bone);
            _points.Remove(joint);
            _bones[joint] = bone;
            return this;
        }

        /// <summary>Makes <paramref name="bone"/> a position-only point for <paramref name="joint"/> (replacing the joint's entry, if any).</summary>
        public JointMap MapPoint(string joint, string bone)
        {
            CheckNames(joint, bone);
            _bones.Remove(joint);
            _points[joint] = bone;
            return this;
        }

        /// <summary>Removes the joint's entry of either kind; returns whether there was one.</summary>
        public bool Remove(string joint) => _bones.Remove(joint) | _points.Remove(joint);

        /// <summary>
        /// Checks the map against a skeleton and a rig; throws <see cref="ArgumentException"/>
        /// listing every problem: unknown joints, bone entries naming bones the rig lacks, a
        /// bone targeted twice, the server's root unmapped, or a mapped bone above the root's bone.
        /// </summary>
        public void Validate(ServerSkeleton skeleton, HumanoidRig rig)
        {
            var problems = new List<string>();
            var targeted = new Dictionary<string, string>(StringComparer.Ordinal);
            foreach (var pair in _bones.Concat(_points).OrderBy(p => p.Key, StringComparer.Ordinal))
            {
                var joint = pair.Key;
                var bone = pair.Value;
                var isPoint = _points.ContainsKey(joint);
                if (skeleton.IndexOf(joint) < 0)
                    problems.Add($"joint '{joint}' is not in the server's skeleton (its joints: {string.Join(", ", skeleton.JointNames)})");
                if (rig.IndexOf(bone) < 0)
                {
                    if (!isPoint)
                        problems.Add($"joint '{joint}' is mapped to bone '{bone}', which the rig does not have (map it to another bone, or Remove(\"{joint}\") to leave it out)");
                    continue;
                }
                if (targeted.TryGetValue(bone, out var other))
                    problems.Add($"bone '{bone}' is the target of both '{other}' and '{joint}'");
                else
                    targeted.Add(bone, joint);
            }
            var rootJoint = skeleton.JointNames[0];
            if (!_bones.TryGetValue(rootJoint, out var rootBoneName))
            {
                problems.Add($"the server's root joint '{rootJoint}' must be mapped to a bone (usually \"Hips\"): that bone carries the pose's position");
            }
            else
            {
                var rootBone = rig.IndexOf(rootBoneName);
                if (rootBone >= 0)
                {
                    foreach (var pair in _bones)
                    {
                        var bone = rig.IndexOf(pair.Value);
                        if (bone >= 0 && bone != rootBone && rig.IsSelfOrAncestor(bone, rootBone))
                            problems.Add($"bone '{pair.Value}' (joint '{pair.Key}') is above the root's bone '{rootBoneName}' in the rig; only bones below it can follow joints");
                    }
                }
            }
            if (problems.Count > 0)
            {
                var message = new StringBuilder("the joint map does not fit the skeleton and rig:");
                foreach (var problem in problems)
                    message.Append("\n  - ").Append(problem);
                throw new ArgumentException(message.ToString());
            }
        }

        private static void CheckNames(string joint, string bone)
        {
            if (string.IsNullOrEmpty(joint))
                throw new ArgumentException("joint name is empty", nameof(joint));
            if (string.IsNullOrEmpty(bone))
                throw new ArgumentException("bone name is empty", nameof(bone));
        }
    }
}
