using System;
using System.Collections.Generic;
using System.Numerics;
using ProtoRes.Posing.Kinematics;
using ProtoRes.Posing.Retargeting;

namespace ProtoRes.Posing.Tests.Support
{
    /// <summary>How <see cref="SyntheticRigs.FromServerSkeleton"/> builds a rig.</summary>
    public sealed class SyntheticRigOptions
    {
        /// <summary>Character metres per server metre (1.3 = a rig 30% larger).</summary>
        public float Scale { get; set; } = 1f;

        /// <summary>When set, every bone gets a random rest rotation (random bone axes).</summary>
        public Random? RandomAxes { get; set; }

        /// <summary>Insert unmapped extra bones: an "Armature" root above Hips, "UpperChest" between Chest and Neck, a leaf "LeftForeArmTwist".</summary>
        public bool ExtraBones { get; set; }

        /// <summary>Rotate each arm (upper arm and below) this many degrees down about its shoulder: an A-pose.</summary>
        public float ArmsDownDegrees { get; set; }

        /// <summary>Per server joint, a factor on its rest offset (a non-proportional rig); missing = 1.</summary>
        public Dictionary<string, float> LengthFactors { get; } = new Dictionary<string, float>();
    }

    /// <summary>
    /// Test-only Unity-convention humanoid rigs made from a server skeleton: bones named by a
    /// joint map, positions from the server's rest offsets mirrored into Unity (standing on the
    /// character's origin), optional random axes, extra bones, an A-pose and other proportions.
    /// </summary>
    public static class SyntheticRigs
    {
        /// <summary>Builds the rig; bones are listed parents first.</summary>
        public static HumanoidRig FromServerSkeleton(ServerSkeleton skeleton, JointMap map, SyntheticRigOptions options)
        {
            var boneOfJoint = new Dictionary<string, string>(StringComparer.Ordinal);
            foreach (var pair in map.Bones) boneOfJoint[pair.Key] = pair.Value;
            foreach (var pair in map.Points) boneOfJoint[pair.Key] = pair.Value;

            // Bones are built from relative vectors (parent → bone, character space), never by
            // subtracting absolute positions, so a proportional rig is proportional to float precision.
            var count = skeleton.JointCount;
            var server = new Vector3[count];
            server[0] = skeleton.RestOffsets[0];
            var scaledOffsets = new Vector3[count];
            for (var j = 0; j < count; j++)
            {
                var factor = options.LengthFactors.TryGetValue(skeleton.JointNames[j], out var f) ? f : 1f;
                scaledOffsets[j] = skeleton.RestOffsets[j] * factor;
                if (j > 0) server[j] = server[skeleton.Parents[j]] + scaledOffsets[j];
            }
            var lowest = float.MaxValue;
            foreach (var p in server) lowest = Math.Min(lowest, p.Y);

            var names = new List<string>();
            var parents = new List<int>();
            var relative = new List<Vector3>(); // parent → bone (the root's: its position)
            var indexOfJoint = new int[count];
            var armRootOf = new List<int>(); // per bone: index of the upper-arm bone above it (A-pose), or -1
            if (options.ExtraBones)
            {
                names.Add("Armature");
                parents.Add(-1);
                relative.Add(new Vector3(0.01f, 0.02f, -0.03f));
                armRootOf.Add(-1);
            }
            for (var j = 0; j < count; j++)
            {
                var jointName = skeleton.JointNames[j];
                Vector3 offset;
                if (j == 0)
                {
                    var rootPosition = CoordinateFrames.ToUnity(server[0] - new Vector3(0f, lowest, 0f)) * options.Scale;
                    offset = options.ExtraBones ? rootPosition - relative[0] : rootPosition;
                }
                else
                {
                    offset = CoordinateFrames.ToUnity(scaledOffsets[j]) * options.Scale;
                }
                var parent = j == 0 ? (options.ExtraBones ? 0 : -1) : indexOfJoint[skeleton.Parents[j]];
                if (options.ExtraBones && jointName == "neck")
                {
                    // UpperChest 40% of the way from Chest to Neck.
                    names.Add("UpperChest");
                    parents.Add(parent);
                    relative.Add(offset * 0.4f);
                    armRootOf.Add(armRootOf[parent]);
                    parent = names.Count - 1;
                    offset -= offset * 0.4f;
                }
                if (!boneOfJoint.TryGetValue(jointName, out var boneName))
                    boneName = "Extra_" + jointName;
                names.Add(boneName);
                parents.Add(parent);
                relative.Add(offset);
                var isUpperArm = boneName == "LeftUpperArm" || boneName == "RightUpperArm";
                armRootOf.Add(isUpperArm ? names.Count - 1 : parent >= 0 ? armRootOf[parent] : -1);
                indexOfJoint[j] = names.Count - 1;
            }
            if (options.ExtraBones)
            {
                // A leaf twist bone halfway along the left forearm.
                var lower = names.IndexOf("LeftLowerArm");
                var hand = names.IndexOf("LeftHand");
                names.Add("LeftForeArmTwist");
                parents.Add(lower);
                relative.Add(relative[hand] * 0.5f);
                armRootOf.Add(armRootOf[lower]);
            }

            var boneCount = names.Count;
            var worldRotations = new Quaternion[boneCount];
            for (var b = 0; b < boneCount; b++)
                worldRotations[b] = options.RandomAxes != null ? RandomRotation(options.RandomAxes) : Quaternion.Identity;

            if (options.ArmsDownDegrees != 0f)
            {
                for (var b = 0; b < boneCount; b++)
                {
                    var root = armRootOf[b];
                    if (root < 0) continue;
                    // Unity's left arm points to -X: rotating it down is +angle about +Z; the right arm's is -angle.
                    var sign = names[root] == "LeftUpperArm" ? 1f : -1f;
                    var down = Quaternion.CreateFromAxisAngle(Vector3.UnitZ, sign * options.ArmsDownDegrees * (float)Math.PI / 180f);
                    if (b != root)
                        relative[b] = Vector3.Transform(relative[b], down); // the whole arm turns about the shoulder
                    worldRotations[b] = Quaternion.Normalize(down * worldRotations[b]);
                }
            }

            var bones = new HumanoidBone[boneCount];
            for (var b = 0; b < boneCount; b++)
            {
                var parent = parents[b];
                if (parent < 0)
                {
                    bones[b] = new HumanoidBone(names[b], -1, relative[b], worldRotations[b]);
                    continue;
                }
                var inverseParent = Quaternion.Inverse(worldRotations[parent]);
                bones[b] = new HumanoidBone(names[b], parent, Vector3.Transform(relative[b], inverseParent),
                    Quaternion.Normalize(inverseParent * worldRotations[b]));
            }
            return new HumanoidRig(bones);
        }

        /// <summary>A uniformly random rotation (normalised 4-D Gaussian).</summary>
        public static Quaternion RandomRotation(Random random) =>
            Quaternion.Normalize(new Quaternion(Gaussian(random), Gaussian(random), Gaussian(random), Gaussian(random)));

        /// <summary>A random rotation of at most <paramref name="maxDegrees"/> about a random axis.</summary>
        public static Quaternion RandomRotation(Random random, float maxDegrees)
        {
            var axis = Vector3.Normalize(new Vector3(Gaussian(random), Gaussian(random), Gaussian(random)));
            var angle = (float)(random.NextDouble() * maxDegrees * Math.PI / 180.0);
            return Quaternion.CreateFromAxisAngle(axis, angle);
        }

        /// <summary>A random server pose: every local rotation within <paramref name="maxDegrees"/>, the root near 0.9 m up.</summary>
        public static SolvedPose RandomServerPose(ServerSkeleton skeleton, Random random, float maxDegrees = 60f)
        {
            var local = new Quaternion[skeleton.JointCount];
            for (var j = 0; j < local.Length; j++)
                local[j] = RandomRotation(random, maxDegrees);
            var root = new Vector3((float)random.NextDouble() - 0.5f, 0.9f + 0.1f * (float)random.NextDouble(), (float)random.NextDouble() - 0.5f);
            return new SolvedPose(7, 0, root, local);
        }

        /// <summary>A standard normal sample (Box–Muller).</summary>
        public static float Gaussian(Random random)
        {
            var u = 1.0 - random.NextDouble();
            var v = random.NextDouble();
            return (float)(Math.Sqrt(-2.0 * Math.Log(u)) * Math.Cos(2.0 * Math.PI * v));
        }
    }
}
