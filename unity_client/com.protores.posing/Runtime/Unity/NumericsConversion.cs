#nullable enable
using UnityEngine;

namespace ProtoRes.Posing.Unity
{
    /// <summary>
    /// UnityEngine ⇄ System.Numerics value types, component for component. This is a change of
    /// TYPE only, never of frame: both sides are Unity's convention (the core's
    /// <c>CoordinateFrames</c> alone converts to the server's frame).
    /// </summary>
    public static class NumericsConversion
    {
        /// <summary>Same x, y, z.</summary>
        public static System.Numerics.Vector3 AsNumerics(this Vector3 v) => new System.Numerics.Vector3(v.x, v.y, v.z);

        /// <summary>Same x, y, z, w.</summary>
        public static System.Numerics.Quaternion AsNumerics(this Quaternion q) => new System.Numerics.Quaternion(q.x, q.y, q.z, q.w);

        /// <summary>Same x, y, z.</summary>
        public static Vector3 AsUnity(this System.Numerics.Vector3 v) => new Vector3(v.X, v.Y, v.Z);

        /// <summary>Same x, y, z, w.</summary>
        public static Quaternion AsUnity(this System.Numerics.Quaternion q) => new Quaternion(q.X, q.Y, q.Z, q.W);
    }
}
