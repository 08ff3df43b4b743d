#nullable enable

namespace ProtoRes.Posing.Client
{
    /// <summary>
    /// Holds at most one item waiting to be sent, with the time it was put there: a newer item
    /// replaces an older unsent one (latest wins). Not thread-safe: the owner locks.
    /// </summary>
    internal sealed class LatestWinsSlot<T> where T : class
    {
        private T? _item;
        private long _at;

        /// <summary>0 or 1.</summary>
        public int Count => _item == null ? 0 : 1;

        /// <summary>Puts <paramref name="item"/> in the slot; true when it replaced an unsent one.</summary>
        public bool Put(T item, long at)
        {
            var replaced = _item != null;
            _item = item;
            _at = at;
            return replaced;
        }

        /// <summary>Takes the item out, leaving the slot empty; false when there was none.</summary>
        public bool TryTake(out T item, out long at)
        {
            if (_item == null)
            {
                item = null!;
                at = 0;
                return false;
            }
            item = _item;
            at = _at;
            _item = null;
            return true;
        }

        /// <summary>
        /// Puts an item back (e.g. a resend after a break) only if the slot is empty: a newer
        /// item waiting there wins. True when it went back in.
        /// </summary>
        public bool PutBackIfEmpty(T item, long at)
        {
            if (_item != null)
                return false;
            _item = item;
            _at = at;
            return true;
        }
    }
}
