#nullable enable
using System;
using System.Collections.Generic;

namespace ProtoRes.Posing.Client
{
    /// <summary>
    /// The server's answer to the <c>GetInfo</c> handshake (the wire's <c>ServerInfo</c>):
    /// protocol, versions, the served model and the server's limits. Immutable. The property
    /// names are the wire fields' (<c>model_id</c> → <see cref="ModelId"/>).
    /// </summary>
    public sealed class PoseServerInfo
    {
        private PoseServerInfo(Protores.V1.ServerInfo message)
        {
            ProtocolVersion = message.ProtocolVersion;
            ProtocolMajor = message.ProtocolMajor;
            ServerVersion = message.ServerVersion;
            ModelId = message.ModelId;
            Architecture = message.Architecture;
            NumJoints = message.NumJoints;
            var names = new string[message.JointNames.Count];
            message.JointNames.CopyTo(names, 0);
            JointNames = Array.AsReadOnly(names);
            MaxEffectors = message.MaxEffectors;
            DefaultRefineIterations = message.DefaultRefineIterations;
            MaxBatch = message.MaxBatch;
            MaxRequestBytes = message.MaxRequestBytes;
            Device = message.Device;
            MaxStreams = message.MaxStreams;
            StreamIdleTimeoutSeconds = message.StreamIdleTimeoutSeconds;
            MaxConcurrentCalls = message.MaxConcurrentCalls;
        }

        /// <summary>The protocol the server speaks, e.g. <c>protores.v1/1</c>.</summary>
        public string ProtocolVersion { get; }

        /// <summary>The protocol's major version (see <see cref="ProtocolHandshake.ClientMajor"/>).</summary>
        public uint ProtocolMajor { get; }

        /// <summary>The server's protores package version, e.g. <c>0.1.0</c>.</summary>
        public string ServerVersion { get; }

        /// <summary>The served checkpoint's name plus a short hash of its weights, e.g. <c>default-1a2b3c4d</c>.</summary>
        public string ModelId { get; }

        /// <summary>The network architecture's name, e.g. <c>protores</c>.</summary>
        public string Architecture { get; }

        /// <summary>The number of joints of the served skeleton.</summary>
        public uint NumJoints { get; }

        /// <summary>The joint names in index order (as <c>ServerSkeleton.JointNames</c>).</summary>
        public IReadOnlyList<string> JointNames { get; }

        /// <summary>The most effectors one request may carry.</summary>
        public uint MaxEffectors { get; }

        /// <summary>What <see cref="SolveSettings.RefineIterations"/> = 0 means: at most this many refinement iterations (0 = off).</summary>
        public int DefaultRefineIterations { get; }

        /// <summary>The largest number of requests solved in one forward pass (1 = batching off).</summary>
        public uint MaxBatch { get; }

        /// <summary>The largest request the server accepts, in bytes.</summary>
        public uint MaxRequestBytes { get; }

        /// <summary>Where the server solves: <c>cpu</c> or <c>cuda</c>.</summary>
        public string Device { get; }

        /// <summary>The most <c>SolveStream</c>s open at once (0 = no limit of its own).</summary>
        public uint MaxStreams { get; }

        /// <summary>
        /// Seconds a stream may send nothing (while none of its requests is being solved) before
        /// the server closes it with <c>DEADLINE_EXCEEDED</c>; 0 = never.
        /// </summary>
        public double StreamIdleTimeoutSeconds { get; }

        /// <summary>The most calls and streams served at once (0 = not announced).</summary>
        public uint MaxConcurrentCalls { get; }

        /// <summary>E.g. <c>protores.v1/1 server 0.1.0 model default-1a2b3c4d on cpu</c>.</summary>
        public override string ToString() => $"{ProtocolVersion} server {ServerVersion} model {ModelId} on {Device}";

        /// <summary>Reads the wire message: the one place a <c>protores.v1.ServerInfo</c> becomes this type.</summary>
        internal static PoseServerInfo FromMessage(Protores.V1.ServerInfo message)
        {
            if (message == null)
                throw new ArgumentNullException(nameof(message));
            return new PoseServerInfo(message);
        }
    }
}
