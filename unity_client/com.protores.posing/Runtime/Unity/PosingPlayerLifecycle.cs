#nullable enable
using ProtoRes.Posing.Session;
using UnityEngine;

namespace ProtoRes.Posing.Unity
{
    /// <summary>
    /// Closes every connection (rigs' and bare <c>PoseClient</c>s alike) when a player quits; the
    /// editor has its own hooks in Editor/.
    /// </summary>
    internal static class PosingPlayerLifecycle
    {
        private static bool _hooked;

        [RuntimeInitializeOnLoadMethod]
        private static void Hook()
        {
            // Statics survive entering play mode when domain reload is off: hook once.
            if (_hooked)
                return;
            _hooked = true;
            Application.quitting += () => PosingConnectionRegistry.DisposeAll(Debug.LogException);
        }
    }
}
