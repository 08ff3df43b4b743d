#nullable enable

namespace ProtoRes.Posing.Client
{
    /// <summary>The version check of the <c>GetInfo</c> handshake, as a pure function.</summary>
    public static class ProtocolHandshake
    {
        /// <summary>The protocol major version this client speaks.</summary>
        public const uint ClientMajor = 1;

        /// <summary>The protocol version string this client speaks.</summary>
        public const string ClientVersion = "protores.v1/1";

        /// <summary>
        /// Throws <see cref="ProtocolMismatchException"/> unless <paramref name="info"/> has this
        /// client's protocol major (minor differences only add fields and are fine).
        /// </summary>
        public static void Check(PoseServerInfo info, string address = "")
        {
            if (info.ProtocolMajor != ClientMajor)
            {
                var version = info.ProtocolVersion.Length > 0 ? info.ProtocolVersion : "protores.v1/" + info.ProtocolMajor;
                throw new ProtocolMismatchException(info.ProtocolMajor, version, ClientMajor, address);
            }
        }
    }
}
