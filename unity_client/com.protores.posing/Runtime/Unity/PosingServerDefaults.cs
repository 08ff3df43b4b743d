#nullable enable
using System;

namespace ProtoRes.Posing.Unity
{
    /// <summary>
    /// The server address and token a <see cref="ProtoResPosingRig"/> uses when its own address
    /// field is empty. In the editor, Project Settings › ProtoRes Posing fills these in at load and
    /// whenever they change; in a player, set them from your own code before the rig connects.
    /// </summary>
    public static class PosingServerDefaults
    {
        /// <summary>The address <c>protores serve</c> listens on by default (IPv4 loopback, not "localhost", which may resolve to ::1).</summary>
        public const string BuiltInAddress = "http://127.0.0.1:50051";

        private static string _address = BuiltInAddress;

        /// <summary>The default server address (an absolute http:// or https:// URI).</summary>
        public static string Address
        {
            get => _address;
            set => _address = string.IsNullOrWhiteSpace(value) ? BuiltInAddress : value.Trim();
        }

        /// <summary>The bearer token sent as per-call metadata, or null for none.</summary>
        public static string? Token { get; set; }

        /// <summary>Parses an address as the rig uses it; throws <see cref="FormatException"/> with a hint when it is not http(s)://HOST:PORT.</summary>
        public static Uri ParseAddress(string address)
        {
            if (!Uri.TryCreate(address.Trim(), UriKind.Absolute, out var uri) || (uri.Scheme != "http" && uri.Scheme != "https"))
                throw new FormatException($"'{address}' is not a server address; write it as {BuiltInAddress}");
            return uri;
        }
    }
}
