#nullable enable
using System;
using System.Collections.Generic;
using System.Numerics;

namespace ProtoRes.Posing.Kinematics
{
    /// <summary>
    /// The one place where the server's frame and Unity's frame meet.
    /// <para>
    /// Server: right-handed, Y up, metres; its CMU rig faces +Z with its left side at +X.
    /// Unity: left-handed, Y up; characters face +Z with their right side at +X.
    /// The conversion mirrors X: with <c>M = diag(-1, 1, 1)</c>, points and directions map
    /// <c>p → M p</c> and rotations <c>R → M R M</c>, which for a quaternion (x, y, z, w) is
    /// (x, -y, -z, w). Both maps are their own inverse and respect products
    /// (<c>C(ab) = C(a) C(b)</c>), so world and local rotations convert with the same formula,
    /// and <c>C(q) · C(v) = C(q · v)</c> for a rotated vector.
    /// </para>
    /// <para>
    /// The math here works on coordinate triples: Unity's and System.Numerics' quaternion
    /// products and vector rotations are the same formulas, only the picture differs.
    /// </para>
    /// </summary>
    public static class CoordinateFrames
    {
        /// <summary>Mirrors a point or direction across the YZ plane: (x, y, z) → (-x, y, z).</summary>
        public static Vector3 MirrorX(Vector3 value) => new Vector3(-value.X, value.Y, value.Z);

        /// <summary>
        /// Conjugates a rotation by the X mirror (<c>M R M</c>): (x, y, z, w) → (x, -y, -z, w).
        /// The rotation axis is mirrored as a point and, the mirror flipping handedness, the
        /// angle changes sign; together that leaves x and negates y and z.
        /// </summary>
        public static Quaternion MirrorX(Quaternion value) => new Quaternion(value.X, -value.Y, -value.Z, value.W);

        /// <summary>A point or direction from the server's frame into Unity's.</summary>
        public static Vector3 ToUnity(Vector3 serverValue) => MirrorX(serverValue);

        /// <summary>A point or direction from Unity's frame into the server's.</summary>
        public static Vector3 ToServer(Vector3 unityValue) => MirrorX(unityValue);

        /// <summary>A rotation (world or local) from the server's frame into Unity's.</summary>
        public static Quaternion ToUnity(Quaternion serverValue) => MirrorX(serverValue);

        /// <summary>A rotation (world or local) from Unity's frame into the server's.</summary>
        public static Quaternion ToServer(Quaternion unityValue) => MirrorX(unityValue);

        /// <summary>
        /// Mirrors every point or direction of <paramref name="source"/> into
        /// <paramref name="destination"/> (same length; the two may be the same array).
        /// The conversion is its own inverse, so this serves both directions.
        /// </summary>
        public static void MirrorX(IReadOnlyList<Vector3> source, Vector3[] destination)
        {
            CheckLengths(source.Count, destination.Length);
            for (var i = 0; i < destination.Length; i++)
                destination[i] = MirrorX(source[i]);
        }

        /// <summary>
        /// Mirrors every rotation of <paramref name="source"/> into <paramref name="destination"/>
        /// (same length; the two may be the same array). Serves both directions.
        /// </summary>
        public static void MirrorX(IReadOnlyList<Quaternion> source, Quaternion[] destination)
        {
            CheckLengths(source.Count, destination.Length);
            for (var i = 0; i < destination.Length; i++)
                destination[i] = MirrorX(source[i]);
        }

        private static void CheckLengths(int source, int destination)
        {
            if (source != destination)
                throw new ArgumentException($"source has {source} values but destination has room for {destination}");
        }
    }
}
