using System.Collections.Generic;
using System.Numerics;
using ProtoRes.Posing.Client;

namespace ProtoRes.Posing.Tests.Client
{
    /// <summary>Effector sets for the shipped CMU model (server frame).</summary>
    public static class Poses
    {
        /// <summary>Feet planted, the right hand at a point that moves with <paramref name="t"/> in [0, 1].</summary>
        public static IReadOnlyList<PoseEffector> Reach(double t)
        {
            var x = (float)(-0.45 + 0.3 * t);
            return new[]
            {
                EffectorFactory.Position("lFoot", new Vector3(0.10f, 0.09f, -0.05f)),
                EffectorFactory.Position("rFoot", new Vector3(-0.10f, 0.09f, -0.05f)),
                EffectorFactory.Position("rHand", new Vector3(x, 1.40f, 0.40f)),
            };
        }
    }
}
