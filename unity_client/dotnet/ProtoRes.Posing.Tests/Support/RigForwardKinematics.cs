using System.Numerics;
using ProtoRes.Posing.Retargeting;

namespace ProtoRes.Posing.Tests.Support
{
    /// <summary>
    /// What Unity does with a retargeted pose, written independently of the core: set each
    /// bone's localRotation (and the hips' localPosition), then compose transforms
    /// (world = parent.rotation * local, position = parent.position + parent.rotation * localPosition).
    /// </summary>
    public static class RigForwardKinematics
    {
        /// <summary>World positions and rotations in the character's space.</summary>
        public static (Vector3[] Positions, Quaternion[] Rotations) Compute(HumanoidRig rig, RetargetedPose pose)
        {
            var count = rig.BoneCount;
            var positions = new Vector3[count];
            var rotations = new Quaternion[count];
            for (var b = 0; b < count; b++)
            {
                var bone = rig.Bones[b];
                var localPosition = b == pose.HipsBoneIndex ? pose.HipsLocalPosition : bone.RestLocalPosition;
                if (bone.ParentIndex < 0)
                {
                    positions[b] = localPosition;
                    rotations[b] = pose.LocalRotations[b];
                }
                else
                {
                    var parent = bone.ParentIndex;
                    positions[b] = positions[parent] + Vector3.Transform(localPosition, rotations[parent]);
                    rotations[b] = rotations[parent] * pose.LocalRotations[b];
                }
            }
            return (positions, rotations);
        }
    }
}
