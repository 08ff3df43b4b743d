#nullable enable
using ProtoRes.Posing.LocalServer;
using ProtoRes.Posing.Unity;
using UnityEditor;
using UnityEngine;

namespace ProtoRes.Posing.Editor
{
    /// <summary>
    /// Project-wide settings (ProjectSettings/ProtoResPosingSettings.asset, meant to be committed):
    /// the server address and the local-server command. The token is NOT here: it lives in
    /// EditorPrefs (per user and machine, outside the project), because ProjectSettings/ is shared
    /// through version control and a token is a per-user secret.
    /// </summary>
    [FilePath("ProjectSettings/ProtoResPosingSettings.asset", FilePathAttribute.Location.ProjectFolder)]
    public sealed class ProtoResPosingSettings : ScriptableSingleton<ProtoResPosingSettings>
    {
        [SerializeField]
        private string serverAddress = PosingServerDefaults.BuiltInAddress;

        [SerializeField]
        private string localServerCommandLine = LocalServerCommand.DefaultCommandLine;

        [SerializeField]
        private string localServerWorkingDirectory = "";

        [SerializeField]
        private bool restartLocalServerAfterReload = true;

        /// <summary>The server address rigs use when their own field is empty.</summary>
        public string ServerAddress
        {
            get => serverAddress;
            set
            {
                serverAddress = string.IsNullOrWhiteSpace(value) ? PosingServerDefaults.BuiltInAddress : value.Trim();
                Save(true);
                ApplyToRuntimeDefaults();
            }
        }

        /// <summary>The command line that starts a local server (quoting rules: <see cref="LocalServerCommand"/>).</summary>
        public string LocalServerCommandLine
        {
            get => localServerCommandLine;
            set
            {
                localServerCommandLine = value ?? "";
                Save(true);
            }
        }

        /// <summary>Its working directory; empty = the project folder.</summary>
        public string LocalServerWorkingDirectory
        {
            get => localServerWorkingDirectory;
            set
            {
                localServerWorkingDirectory = value ?? "";
                Save(true);
            }
        }

        /// <summary>Whether a local server stopped for a domain reload starts again afterwards.</summary>
        public bool RestartLocalServerAfterReload
        {
            get => restartLocalServerAfterReload;
            set
            {
                restartLocalServerAfterReload = value;
                Save(true);
            }
        }

        // One key per project (EditorPrefs are shared by all projects of the user).
        private static string TokenKey => "ProtoResPosing.Token:" + Application.dataPath;

        /// <summary>The bearer token, from EditorPrefs (this user, this machine, this project); empty = none.</summary>
        public static string Token
        {
            get => EditorPrefs.GetString(TokenKey, "");
            set
            {
                if (string.IsNullOrEmpty(value))
                    EditorPrefs.DeleteKey(TokenKey);
                else
                    EditorPrefs.SetString(TokenKey, value);
                ApplyToRuntimeDefaults();
            }
        }

        /// <summary>Copies address and token into <see cref="PosingServerDefaults"/>, where rigs read them.</summary>
        public static void ApplyToRuntimeDefaults()
        {
            PosingServerDefaults.Address = instance.serverAddress;
            var token = Token;
            PosingServerDefaults.Token = token.Length == 0 ? null : token;
        }
    }
}
