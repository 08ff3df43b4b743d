#nullable enable
using System;
using System.Collections.Generic;

namespace ProtoRes.Posing.Session
{
    /// <summary>
    /// A thread-safe set of live objects that a registry closes all at once (reloads, play-mode
    /// changes, quit): the registries of connections, their owners and bare clients share it.
    /// </summary>
    internal sealed class LiveSet<T> where T : class
    {
        private readonly object _gate = new object();
        private readonly HashSet<T> _live = new HashSet<T>();

        public int Count
        {
            get { lock (_gate) return _live.Count; }
        }

        public void Add(T item)
        {
            lock (_gate)
                _live.Add(item);
        }

        public void Remove(T item)
        {
            lock (_gate)
                _live.Remove(item);
        }

        /// <summary>
        /// Runs <paramref name="close"/> on every member (emptying the set first when
        /// <paramref name="forget"/>); returns how many it counted. One that throws does not
        /// keep the others open: its error goes to <paramref name="onError"/>.
        /// </summary>
        public int CloseAll(Func<T, bool> close, bool forget, Action<Exception>? onError)
        {
            T[] all;
            lock (_gate)
            {
                all = new T[_live.Count];
                _live.CopyTo(all);
                if (forget)
                    _live.Clear();
            }
            var counted = 0;
            foreach (var item in all)
            {
                try
                {
                    if (close(item))
                        counted++;
                }
                catch (Exception error)
                {
                    onError?.Invoke(error);
                }
            }
            return counted;
        }
    }
}
