using System;
using System.Linq;
using System.Threading.Tasks;
using ProtoRes.Posing.LocalServer;
using Xunit;

namespace ProtoRes.Posing.Tests.LocalServer
{
    /// <summary>The log keeps only the newest lines, in order, under concurrent writers.</summary>
    public class LocalServerLogTests
    {
        [Fact]
        public void KeepsTheNewestLinesOldestFirst()
        {
            var log = new LocalServerLog(3);
            Assert.Empty(log.Tail(10));
            for (var i = 1; i <= 7; i++)
                log.Add("line " + i);
            log.Add(null);
            Assert.Equal(7, log.TotalLines);
            Assert.Equal(new[] { "line 5", "line 6", "line 7" }, log.Tail(10));
            Assert.Equal(new[] { "line 6", "line 7" }, log.Tail(2));
            Assert.Equal("line 6\nline 7\n", log.TailText(2));
        }

        [Fact]
        public void ConcurrentWritersLoseNothingTheRingKeeps()
        {
            var log = new LocalServerLog(50_000);
            Parallel.For(0, 4, w =>
            {
                for (var i = 0; i < 10_000; i++)
                    log.Add($"{w}:{i}");
            });
            Assert.Equal(40_000, log.TotalLines);
            var lines = log.Tail(int.MaxValue);
            Assert.Equal(40_000, lines.Distinct().Count());
            // Per writer the lines stay in the order written.
            for (var w = 0; w < 4; w++)
            {
                var mine = lines.Where(l => l.StartsWith(w + ":", StringComparison.Ordinal))
                    .Select(l => int.Parse(l.Substring(l.IndexOf(':') + 1))).ToArray();
                Assert.Equal(Enumerable.Range(0, 10_000), mine);
            }
        }

        [Fact]
        public void RefusesAnEmptyRing()
        {
            Assert.Throws<ArgumentOutOfRangeException>(() => new LocalServerLog(0));
        }
    }
}
