#nullable enable
using System;

namespace ProtoRes.Posing.Client
{
    /// <summary>The server speaks another major version of the protocol than this client.</summary>
    public sealed class ProtocolMismatchException : ProtoResException
    {
        /// <summary>The server's <c>protocol_major</c>.</summary>
        public uint ServerMajor { get; }

        /// <summary>The server's <c>protocol_version</c> string, e.g. "protores.v1/2".</summary>
        public string ServerVersion { get; }

        /// <summary>This client's major version (<see cref="ProtocolHandshake.ClientMajor"/>).</summary>
        public uint ClientMajor { get; }

        /// <summary>Builds the exception with a message naming both versions.</summary>
        public ProtocolMismatchException(uint serverMajor, string serverVersion, uint clientMajor, string address)
            : base($"the server{(address.Length > 0 ? " at " + address : "")} speaks '{serverVersion}' " +
                   $"(protocol major {serverMajor}); this client speaks '{ProtocolHandshake.ClientVersion}' " +
                   $"(protocol major {clientMajor})")
        {
            ServerMajor = serverMajor;
            ServerVersion = serverVersion;
            ClientMajor = clientMajor;
        }
    }
}
