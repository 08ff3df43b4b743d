#nullable enable
using System;
using System.Collections.Generic;
using ProtoRes.Posing.Editing;
using ProtoRes.Posing.LocalServer;
using ProtoRes.Posing.Unity;
using UnityEditor;
using UnityEngine;
using UnityEngine.UIElements;

namespace ProtoRes.Posing.Editor
{
    /// <summary>
    /// Project Settings › ProtoRes Posing: server address, token (kept in EditorPrefs), and a
    /// local <c>protores serve</c> started from a configured command, with its state, ready line
    /// and log tail, so an animator need not open a terminal.
    /// </summary>
    public sealed class ProtoResPosingSettingsProvider : SettingsProvider
    {
        private const string PagePath = "Project/ProtoRes Posing";
        private Vector2 _logScroll;
        private volatile bool _changed;
        // The server's state, log and failure change on its reader threads: one snapshot per Layout.
        private readonly LayoutSnapshot<LocalServerSnapshot> _server = new LayoutSnapshot<LocalServerSnapshot>(
            () => LocalServerSnapshot.Capture(LocalServerHost.Current, LocalServerHost.IsRunning, LocalServerHost.StartError, 60));
        // A delayed field commits in a key event: its message boxes follow at the next Layout.
        private readonly LayoutSnapshot<SettingsPageChecks> _checks = new LayoutSnapshot<SettingsPageChecks>(() =>
            SettingsPageChecks.Capture(ProtoResPosingSettings.instance.ServerAddress, PosingServerDefaults.ParseAddress,
                ProtoResPosingSettings.instance.LocalServerCommandLine));

        /// <summary>Creates the page (Unity calls <see cref="Create"/>).</summary>
        public ProtoResPosingSettingsProvider(string path, SettingsScope scope, IEnumerable<string>? keywords = null)
            : base(path, scope, keywords)
        {
        }

        /// <summary>Registers the page.</summary>
        [SettingsProvider]
        public static SettingsProvider Create() =>
            new ProtoResPosingSettingsProvider(PagePath, SettingsScope.Project,
                new[] { "ProtoRes", "pose", "server", "token", "gRPC", "protores serve" });

        /// <summary>Starts repainting when the server's state or log changes.</summary>
        public override void OnActivate(string searchContext, VisualElement rootElement)
        {
            LocalServerHost.Changed += OnServerChanged;
            EditorApplication.update += RepaintIfChanged;
        }

        /// <summary>Stops repainting.</summary>
        public override void OnDeactivate()
        {
            LocalServerHost.Changed -= OnServerChanged;
            EditorApplication.update -= RepaintIfChanged;
        }

        private void OnServerChanged() => _changed = true;

        private void RepaintIfChanged()
        {
            if (!_changed)
                return;
            _changed = false;
            Repaint();
        }

        /// <summary>Draws the page.</summary>
        public override void OnGUI(string searchContext)
        {
            var settings = ProtoResPosingSettings.instance;
            var layout = Event.current.type == EventType.Layout;
            var server = _server.For(layout);
            var checks = _checks.For(layout);
            EditorGUILayout.LabelField("Server", EditorStyles.boldLabel);
            EditorGUI.BeginChangeCheck();
            var address = EditorGUILayout.DelayedTextField(
                new GUIContent("Address", "http://HOST:PORT of protores serve; rigs with an empty address use this"), settings.ServerAddress);
            if (EditorGUI.EndChangeCheck())
                settings.ServerAddress = address;
            if (checks.AddressWarning != null)
                EditorGUILayout.HelpBox(checks.AddressWarning, MessageType.Warning);
            if (checks.AddressError != null)
                EditorGUILayout.HelpBox(checks.AddressError, MessageType.Error);

            EditorGUI.BeginChangeCheck();
            var token = EditorGUILayout.PasswordField(new GUIContent("Token", "Sent as 'authorization: Bearer TOKEN'; empty = none"),
                ProtoResPosingSettings.Token);
            if (EditorGUI.EndChangeCheck())
                ProtoResPosingSettings.Token = token;
            EditorGUILayout.HelpBox(
                "The token is stored in EditorPrefs for this user and project, never in ProjectSettings/ (which is committed to version control). "
                + "Over http:// it crosses the network in clear text: use https:// (server --tls-cert) for anything but loopback.",
                MessageType.None);

            EditorGUILayout.Space();
            EditorGUILayout.LabelField("Local server", EditorStyles.boldLabel);
            EditorGUI.BeginChangeCheck();
            var commandLine = EditorGUILayout.DelayedTextField(
                new GUIContent("Command", "Started directly (no shell). Quotes: \"…\" or '…'; \\\" is a literal quote; other backslashes are literal."),
                settings.LocalServerCommandLine);
            var workingDirectory = EditorGUILayout.DelayedTextField(new GUIContent("Working directory", "Empty = the project folder"),
                settings.LocalServerWorkingDirectory);
            var restart = EditorGUILayout.Toggle(new GUIContent("Restart after reload",
                "A domain reload stops the local server (it would be orphaned); start it again afterwards"), settings.RestartLocalServerAfterReload);
            if (EditorGUI.EndChangeCheck())
            {
                settings.LocalServerCommandLine = commandLine;
                settings.LocalServerWorkingDirectory = workingDirectory;
                settings.RestartLocalServerAfterReload = restart;
            }
            if (checks.CommandError != null)
                EditorGUILayout.HelpBox(checks.CommandError, MessageType.Error);

            using (new EditorGUILayout.HorizontalScope())
            {
                using (new EditorGUI.DisabledScope(server.IsRunning))
                {
                    if (GUILayout.Button("Start"))
                        LocalServerHost.Start();
                }
                using (new EditorGUI.DisabledScope(!server.IsRunning))
                {
                    if (GUILayout.Button("Stop"))
                        LocalServerHost.Stop();
                }
            }
            if (server.StartError != null)
                EditorGUILayout.HelpBox(server.StartError, MessageType.Error);
            if (!server.HasServer)
                return;

            EditorGUILayout.LabelField("State", server.State + (server.ProcessId.HasValue ? "  (pid " + server.ProcessId.Value + ")" : ""));
            var ready = server.Uri;
            if (ready != null)
            {
                EditorGUILayout.LabelField("Ready line", LocalServerProcess.ReadyLinePrefix + server.Address);
                if (!SameAddress(ready, settings.ServerAddress) && GUILayout.Button("Use " + ready + " as the server address"))
                    settings.ServerAddress = ready.ToString().TrimEnd('/');
            }
            if (server.Failure != null)
                EditorGUILayout.HelpBox(server.Failure, MessageType.Error);

            EditorGUILayout.LabelField("Log (newest last)");
            _logScroll = EditorGUILayout.BeginScrollView(_logScroll, GUILayout.Height(200f));
            EditorGUILayout.SelectableLabel(server.LogTail, EditorStyles.wordWrappedMiniLabel, GUILayout.ExpandHeight(true));
            EditorGUILayout.EndScrollView();
        }

        private static bool SameAddress(Uri ready, string configured)
        {
            return Uri.TryCreate(configured, UriKind.Absolute, out var uri)
                   && uri.Scheme == ready.Scheme && uri.Host == ready.Host && uri.Port == ready.Port;
        }
    }
}
