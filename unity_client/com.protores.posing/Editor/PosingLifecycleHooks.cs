#nullable enable
using ProtoRes.Posing.Session;
using ProtoRes.Posing.Unity;
using UnityEditor;

namespace ProtoRes.Posing.Editor
{
    /// <summary>
    /// Closes every gRPC channel before a domain reload, on play-mode changes and on quit (open
    /// YAHH channels across a reload hang the editor in "Reloading Domain"): every rig's
    /// connection and connect in flight, and every bare <c>PoseClient</c> a user's script made
    /// (<see cref="PosingConnectionRegistry.DisposeAll"/>). Stops the local server around reloads
    /// and on quit without holding the main thread longer than
    /// <see cref="LocalServerHost.MainThreadStopCap"/>, and loads the project settings into the
    /// runtime defaults.
    /// </summary>
    [InitializeOnLoad]
    public static class PosingLifecycleHooks
    {
        static PosingLifecycleHooks()
        {
            AssemblyReloadEvents.beforeAssemblyReload += OnBeforeAssemblyReload;
            EditorApplication.playModeStateChanged += OnPlayModeStateChanged;
            EditorApplication.quitting += OnQuitting;
            ProtoResPosingSettings.ApplyToRuntimeDefaults();
            // Not from inside the static constructor's call stack: starting processes there can run
            // while the editor is still loading assemblies.
            EditorApplication.delayCall += LocalServerHost.RestartIfStoppedForReload;
        }

        private static void OnBeforeAssemblyReload()
        {
            // Channels first, so the server has no calls in flight when it is asked to stop.
            PosingConnectionRegistry.DisposeAll(UnityEngine.Debug.LogException);
            LocalServerHost.StopForReload();
        }

        private static void OnPlayModeStateChanged(PlayModeStateChange change)
        {
            // Leaving edit mode closes the tool's channels; leaving play mode closes the play-mode rigs'.
            if (change == PlayModeStateChange.ExitingEditMode || change == PlayModeStateChange.ExitingPlayMode)
                PosingConnectionRegistry.DisposeAll(UnityEngine.Debug.LogException);
        }

        private static void OnQuitting()
        {
            PosingConnectionRegistry.DisposeAll(UnityEngine.Debug.LogException);
            LocalServerHost.Shutdown();
        }
    }
}
