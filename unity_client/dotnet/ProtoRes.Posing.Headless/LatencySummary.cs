using System;
using System.Collections.Generic;
using System.Linq;

namespace ProtoRes.Posing.Headless
{
    /// <summary>Percentiles of round-trip times in milliseconds, interpolated linearly between
    /// order statistics (numpy.percentile's default, which the Python benchmarks use).</summary>
    internal sealed class LatencySummary
    {
        private readonly double[] _sorted;

        public LatencySummary(IEnumerable<double> milliseconds)
        {
            _sorted = milliseconds.OrderBy(v => v).ToArray();
        }

        public int Count => _sorted.Length;

        public double Percentile(double percent)
        {
            if (_sorted.Length == 0)
                return double.NaN;
            var position = (_sorted.Length - 1) * percent / 100.0;
            var low = (int)Math.Floor(position);
            var high = Math.Min(low + 1, _sorted.Length - 1);
            return _sorted[low] + (_sorted[high] - _sorted[low]) * (position - low);
        }
    }
}
