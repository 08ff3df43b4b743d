using System;
using System.Net.Http;
using System.Threading;
using System.Threading.Tasks;
using ProtoRes.Posing.Client;

namespace ProtoRes.Posing.Headless
{
    /// <summary>Connects a <see cref="PoseClient"/> the .NET way: a SocketsHttpHandler (HTTP/2 over h2c
    /// on http:// addresses), which the core never creates itself (Unity injects YAHH instead).</summary>
    internal static class Connection
    {
        /// <summary>Reads --server and --token (before the caller rejects unknown options).</summary>
        public static PoseClientOptions ReadOptions(CommandLine options)
        {
            var text = options.Text("server", "http://127.0.0.1:50051");
            if (!text.Contains("://", StringComparison.Ordinal))
                text = "http://" + text;  // "127.0.0.1:50051" as the Python CLI accepts it
            if (!Uri.TryCreate(text, UriKind.Absolute, out var address))
                throw new UsageException($"--server {text}: not an address like http://127.0.0.1:50051");
            return new PoseClientOptions
            {
                Address = address,
                HttpHandler = new SocketsHttpHandler(),
                DisposeHttpHandler = true,
                Token = options.Text("token", "") is var token && token.Length > 0 ? token : null,
            };
        }

        public static Task<PoseClient> OpenAsync(PoseClientOptions options, CancellationToken cancellationToken = default) =>
            PoseClient.ConnectAsync(options, cancellationToken);
    }
}
