#nullable enable
using System;
using UnityEngine;

namespace ProtoRes.Posing.Unity
{
    /// <summary>One entry replacing the default CMU → Humanoid joint map: a server joint drives this bone.</summary>
    [Serializable]
    public sealed class JointMapOverride
    {
        /// <summary>The server's joint name (e.g. "lShldr"); see the server's skeleton.</summary>
        [Tooltip("Server joint name, e.g. lShldr (GetSkeleton lists them).")]
        public string serverJoint = "";

        /// <summary>The humanoid bone it drives.</summary>
        public HumanBodyBones bone = HumanBodyBones.Hips;

        /// <summary>True = the joint drives no bone (removes the default mapping).</summary>
        [Tooltip("Checked: this server joint drives no bone.")]
        public bool unmapped;
    }
}
