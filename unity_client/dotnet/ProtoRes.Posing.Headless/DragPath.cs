using System;
using System.Collections.Generic;
using System.Numerics;
using ProtoRes.Posing.Client;

namespace ProtoRes.Posing.Headless
{
    /// <summary>
    /// The benchmark's drag: one effector's position target moves along a circle of
    /// <c>radius</c> metres in the server's XY (frontal) plane, one turn per second, starting
    /// at its position in the file. benchmarks/bench_csharp_client.py gives the Python client
    /// the same path (keep the two in step).
    /// </summary>
    internal sealed class DragPath
    {
        private readonly IReadOnlyList<PoseEffector> _base;
        private readonly int _moving;
        private readonly double _radius;
        private readonly double _hz;

        public DragPath(IReadOnlyList<PoseEffector> effectors, string joint, double radius, double hz)
        {
            _base = effectors;
            _moving = -1;
            for (var i = 0; i < effectors.Count; i++)
                if (effectors[i].JointName == joint && effectors[i].Kind == EffectorKind.Position)
                    _moving = i;
            if (_moving < 0)
                throw new UsageException($"--joint {joint}: the effector file has no position effector on it");
            _radius = radius;
            _hz = hz;
        }

        /// <summary>The effectors of the k-th request (k = 1, 2, ...).</summary>
        public List<PoseEffector> At(long k)
        {
            var angle = 2.0 * Math.PI * k / _hz;
            var effectors = new List<PoseEffector>(_base);
            var moving = _base[_moving];
            var start = moving.Target;
            // In double, rounded once to float, as the Python side does.
            effectors[_moving] = moving.WithTarget(new Vector3(
                (float)(start.X + _radius * (Math.Cos(angle) - 1.0)),
                (float)(start.Y + _radius * Math.Sin(angle)),
                start.Z));
            return effectors;
        }
    }
}
