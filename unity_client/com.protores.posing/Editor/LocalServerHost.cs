#nullable enable
using System;
using System.Collections.Generic;
using ProtoRes.Posing.LocalServer;
using UnityEditor;
using UnityEngine;

namespace ProtoRes.Posing.Editor
{
    /// <summary>
    /// The editor's one local <c>protores serve</c>, started from the command in
    /// <see cref="ProtoResPosingSettings"/>. A domain reload would orphan the process and close
    /// the pipes it writes its log to, so it is stopped before each reload and, when
    /// <see cref="ProtoResPosingSettings.RestartLocalServerAfterReload"/> is on, started again after
    /// (costing the model's load time); it is stopped on quit. Those stops run on the main thread,
    /// which Unity does not let continue until they return, so they are capped at
    /// <see cref="MainThreadStopCap"/> (<see cref="LocalServerProcess.StopWithin"/>: SIGTERM, then a
    /// kill); the settings page's Stop button stops on a pool thread with the full grace period.
    /// </summary>
    public static class LocalServerHost
    {
        private const string RestartKey = "ProtoResPosing.RestartLocalServer";

        /// <summary>
        /// The longest a reload, quit or restart waits on the main thread for the server to leave
        /// after SIGTERM before killing it. Every channel is closed first, so a kill loses nothing.
        /// </summary>
        public static readonly TimeSpan MainThreadStopCap = TimeSpan.FromSeconds(1);

        /// <summary>The current (or last) local server, or null when none was started in this domain.</summary>
        public static LocalServerProcess? Current { get; private set; }

        /// <summary>The last start error that happened before a process existed (e.g. a bad command line), or null.</summary>
        public static string? StartError { get; private set; }

        /// <summary>Raised on any thread when the server's state or log changes (the settings page repaints).</summary>
        public static event Action? Changed;

        /// <summary>Whether a server is starting or running.</summary>
        public static bool IsRunning
        {
            get
            {
                var state = Current?.State;
                return state == LocalServerState.Starting || state == LocalServerState.Ready || state == LocalServerState.Stopping;
            }
        }

        /// <summary>Starts a server from the settings (stopping one already running first).</summary>
        public static void Start()
        {
            StopAndForget();
            StartError = null;
            var settings = ProtoResPosingSettings.instance;
            LocalServerCommand command;
            try
            {
                command = LocalServerCommand.Parse(settings.LocalServerCommandLine);
            }
            catch (FormatException error)
            {
                StartError = "Bad command line: " + error.Message;
                Changed?.Invoke();
                return;
            }
            var options = new LocalServerOptions
            {
                Command = command,
                WorkingDirectory = settings.LocalServerWorkingDirectory,
                Environment = new Dictionary<string, string?>(),
            };
            // The server reads its token from the environment, which keeps it out of the process list.
            var token = ProtoResPosingSettings.Token;
            if (token.Length > 0)
                options.Environment["PROTORES_TOKEN"] = token;
            var server = LocalServerProcess.Start(options);
            server.StateChanged += _ => Changed?.Invoke();
            server.Log.LineAdded += _ => Changed?.Invoke();
            Current = server;
            server.Ready.ContinueWith(t =>
            {
                if (t.Status == System.Threading.Tasks.TaskStatus.RanToCompletion)
                    Debug.Log("ProtoRes Posing: local server ready at " + server.Uri);
                else
                    Debug.LogWarning("ProtoRes Posing: local server failed: " + t.Exception?.InnerException?.Message);
            }, System.Threading.Tasks.TaskScheduler.Default);
            Changed?.Invoke();
        }

        /// <summary>Stops the server on a pool thread (the page shows Stopping, then Exited); the log stays visible.</summary>
        public static void Stop()
        {
            var server = Current;
            if (server != null)
                _ = server.StopAsync();
        }

        /// <summary>Called before a domain reload: stops the server, remembering to restart it after.</summary>
        internal static void StopForReload()
        {
            if (IsRunning && ProtoResPosingSettings.instance.RestartLocalServerAfterReload)
                SessionState.SetBool(RestartKey, true);
            StopAndForget();
        }

        /// <summary>Called after a domain reload.</summary>
        internal static void RestartIfStoppedForReload()
        {
            if (!SessionState.GetBool(RestartKey, false))
                return;
            SessionState.EraseBool(RestartKey);
            Start();
        }

        /// <summary>Called on quit: stops the server and forgets any restart.</summary>
        internal static void Shutdown()
        {
            SessionState.EraseBool(RestartKey);
            StopAndForget();
        }

        private static void StopAndForget()
        {
            var server = Current;
            Current = null;
            if (server == null)
                return;
            // Blocks at most about the cap (normally well under it: the server leaves on SIGTERM).
            server.StopWithin(MainThreadStopCap);
            server.Dispose(); // the handle only: it was stopped or killed just now
        }
    }
}
