#nullable enable
using System;
using System.Collections.Generic;
using System.Numerics;

namespace ProtoRes.Posing.RestPose
{
    /// <summary>
    /// The math of building a humanoid rig's rest pose from a scene hierarchy (Unity layer's
    /// <c>HumanoidRigBuilder</c>), kept here so it is tested without Unity: compose a chain of
    /// local transforms into the character's space, and express a bone relative to its nearest
    /// humanoid ancestor, folding in any non-humanoid nodes between them.
    /// </summary>
    public static class RestPoseComposer
    {
        /// <summary>
        /// Composes a chain top-down (<paramref name="chain"/>[0] is the node just below the
        /// character root, the last is the node itself) into the node's transform in the
        /// character's space, as Unity does: <c>p = p_parent + R_parent · (S_parent ⊙ p_local)</c>,
        /// <c>R = R_parent · R_local</c>, <c>S = S_parent ⊙ S_local</c> (exact for uniform scale; for
        /// non-uniform scale under rotation Unity's lossy scale is an approximation too).
        /// </summary>
        public static NodeTransform Compose(IReadOnlyList<NodeTransform> chain)
        {
            var position = Vector3.Zero;
            var rotation = Quaternion.Identity;
            var scale = Vector3.One;
            foreach (var local in chain)
            {
                position += Vector3.Transform(scale * local.Position, rotation);
                rotation = Quaternion.Normalize(rotation * local.Rotation);
                scale *= local.Scale;
            }
            return new NodeTransform(position, rotation, scale);
        }

        /// <summary>
        /// A bone's rest relative to its humanoid parent, both given in the character's space:
        /// position <c>R_parent⁻¹ · (p − p_parent)</c> (in character units: the parent's scale is
        /// not divided out, because the rig treats every bone's scale as one) and rotation
        /// <c>R_parent⁻¹ · R</c>.
        /// </summary>
        public static (Vector3 Position, Quaternion Rotation) Relative(NodeTransform parent, NodeTransform bone)
        {
            var inverse = Quaternion.Inverse(parent.Rotation);
            return (Vector3.Transform(bone.Position - parent.Position, inverse), Quaternion.Normalize(inverse * bone.Rotation));
        }
    }
}
