using System;
using System.Net.Http;
using System.Threading;
using System.Threading.Tasks;
using ProtoRes.Posing.Client;
using ProtoRes.Posing.Tests.Support;

namespace ProtoRes.Posing.Tests.Client
{
    /// <summary>One plain <c>protores serve</c> shared by the tests of a class.</summary>
    public sealed class PoseServerFixture : IDisposable
    {
        /// <summary>The running server.</summary>
        public ProtoresServer Server { get; } = ProtoresServer.Start();

        /// <summary>Options for a client of <see cref="Server"/> on its own handler, which the client owns.</summary>
        public PoseClientOptions Options(Uri? address = null) => new PoseClientOptions
        {
            Address = address ?? Server.Uri,
            HttpHandler = new SocketsHttpHandler(),
            DisposeHttpHandler = true,
            CallDeadline = TimeSpan.FromSeconds(30),
        };

        /// <summary>A connected client.</summary>
        public Task<PoseClient> ConnectAsync(CancellationToken cancellationToken = default) =>
            PoseClient.ConnectAsync(Options(), cancellationToken);

        /// <inheritdoc />
        public void Dispose() => Server.Dispose();
    }
}
