#nullable enable
using System;
using System.Collections.Generic;
using System.Text;

namespace ProtoRes.Posing.LocalServer
{
    /// <summary>
    /// The newest lines a local server printed (stdout and stderr interleaved in arrival order),
    /// kept in a fixed-size ring so a long-running server never grows the editor's memory.
    /// Thread-safe: lines arrive on the process reader threads, the editor reads on its own.
    /// </summary>
    public sealed class LocalServerLog
    {
        private readonly object _gate = new object();
        private readonly string[] _ring;
        private long _total;

        /// <summary>A log keeping the newest <paramref name="capacity"/> lines.</summary>
        public LocalServerLog(int capacity = 200)
        {
            if (capacity < 1)
                throw new ArgumentOutOfRangeException(nameof(capacity), capacity, "keep at least one line");
            _ring = new string[capacity];
        }

        /// <summary>The most lines kept.</summary>
        public int Capacity => _ring.Length;

        /// <summary>Lines added since the start, including those the ring has since dropped.</summary>
        public long TotalLines
        {
            get { lock (_gate) return _total; }
        }

        /// <summary>Raised after a line is added, on the thread that added it.</summary>
        public event Action<string>? LineAdded;

        /// <summary>Adds one line (a null line is ignored).</summary>
        public void Add(string? line)
        {
            if (line == null)
                return;
            lock (_gate)
            {
                _ring[_total % _ring.Length] = line;
                _total++;
            }
            LineAdded?.Invoke(line);
        }

        /// <summary>The newest <paramref name="count"/> lines (all kept lines when larger), oldest first.</summary>
        public IReadOnlyList<string> Tail(int count)
        {
            lock (_gate)
            {
                var kept = (int)Math.Min(_total, _ring.Length);
                var n = Math.Max(0, Math.Min(count, kept));
                var lines = new string[n];
                for (var k = 0; k < n; k++)
                    lines[k] = _ring[(_total - n + k) % _ring.Length];
                return lines;
            }
        }

        /// <summary>The newest <paramref name="count"/> lines joined by newlines.</summary>
        public string TailText(int count = 40)
        {
            var text = new StringBuilder();
            foreach (var line in Tail(count))
                text.Append(line).Append('\n');
            return text.ToString();
        }
    }
}
