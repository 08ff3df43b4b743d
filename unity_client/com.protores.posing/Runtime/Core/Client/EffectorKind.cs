#nullable enable
namespace ProtoRes.Posing.Client
{
    /// <summary>What a <see cref="PoseEffector"/> asks of its joint.</summary>
    public enum EffectorKind
    {
        /// <summary>The joint's world position should be <see cref="PoseEffector.Target"/>.</summary>
        Position = 1,

        /// <summary>The joint's world rotation should be <see cref="PoseEffector.Rotation"/>.</summary>
        Rotation = 2,

        /// <summary>The joint's local <see cref="PoseEffector.LocalDirection"/> should point at the world point <see cref="PoseEffector.Target"/>.</summary>
        LookAt = 3,
    }
}
