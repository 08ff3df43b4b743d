using System.Numerics;
using ProtoRes.Posing.Kinematics;

namespace ProtoRes.Posing.Tests.Support
{
    /// <summary>
    /// A copy of the shipped model's skeleton (what <c>GetSkeleton</c> returns), so the pure
    /// retargeting tests need no server. <c>ForwardKinematicsServerTests</c> checks it still
    /// equals the server's.
    /// </summary>
    public static class CmuSkeleton
    {
        /// <summary>The 19-joint CMU skeleton (metres, server frame).</summary>
        public static ServerSkeleton Create()
        {
            var names = new[]
            {
                "hip", "abdomen", "chest", "neck", "head", "rShldr", "rForeArm", "rHand", "lShldr", "lForeArm", "lHand",
                "rThigh", "rShin", "rFoot", "rToe", "lThigh", "lShin", "lFoot", "lToe",
            };
            var parents = new[] { -1, 0, 1, 2, 3, 2, 5, 6, 2, 8, 9, 0, 11, 12, 13, 0, 15, 16, 17 };
            var offsets = new[]
            {
                new Vector3(0f, 0f, 0f),
                new Vector3(0f, 0.206881f, -0.0073152f),
                new Vector3(0f, 0.117043f, -0.0048768f),
                new Vector3(0f, 0.221894f, -0.0219456f),
                new Vector3(-0.0024384f, 0.0707133f, 0.012192f),
                new Vector3(-0.1146048f, 0.1731267f, -0.0341376f),
                new Vector3(-0.281742f, -0.017115f, 0.0048768f),
                new Vector3(-0.225879f, 0.00773209f, 0.0707136f),
                new Vector3(0.1146048f, 0.1731267f, -0.0341376f),
                new Vector3(0.281742f, -0.017115f, 0.0048768f),
                new Vector3(0.225879f, 0.00773209f, 0.0707136f),
                new Vector3(-0.0877824f, 0.0264397f, -0.0097536f),
                new Vector3(0f, -0.368199f, 0.0073152f),
                new Vector3(0.0073152f, -0.451104f, -0.0512064f),
                new Vector3(-0.011221f, -0.0369964f, 0.12103f),
                new Vector3(0.0877824f, 0.0264397f, -0.0097536f),
                new Vector3(0f, -0.368199f, 0.0073152f),
                new Vector3(-0.0073152f, -0.451104f, -0.0512064f),
                new Vector3(0.011221f, -0.0369964f, 0.12103f),
            };
            return new ServerSkeleton(names, parents, offsets, new[] { (8, 5), (9, 6), (10, 7), (15, 11), (16, 12), (17, 13), (18, 14) });
        }
    }
}
