#nullable enable
using System.Numerics;

namespace ProtoRes.Posing.RestPose
{
    /// <summary>
    /// A scene node's transform relative to its parent (Unity convention: a Transform's
    /// localPosition, localRotation, localScale, or a SkeletonBone's position, rotation, scale),
    /// or, once composed, relative to the character root.
    /// </summary>
    public readonly struct NodeTransform
    {
        /// <summary>Position in the parent's frame.</summary>
        public Vector3 Position { get; }

        /// <summary>Rotation in the parent's frame.</summary>
        public Quaternion Rotation { get; }

        /// <summary>Scale along the node's own axes.</summary>
        public Vector3 Scale { get; }

        /// <summary>A transform; the rotation is used as given (normalise it first if needed).</summary>
        public NodeTransform(Vector3 position, Quaternion rotation, Vector3 scale)
        {
            Position = position;
            Rotation = rotation;
            Scale = scale;
        }

        /// <summary>No offset, no rotation, unit scale.</summary>
        public static NodeTransform Identity => new NodeTransform(Vector3.Zero, Quaternion.Identity, Vector3.One);
    }
}
