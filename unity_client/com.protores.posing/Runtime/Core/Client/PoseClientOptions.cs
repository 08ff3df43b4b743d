#nullable enable
using System;
using System.Net.Http;

namespace ProtoRes.Posing.Client
{
    /// <summary>How a <see cref="PoseClient"/> reaches its server.</summary>
    public sealed class PoseClientOptions
    {
        /// <summary>
        /// The server, <c>http://HOST:PORT</c> (h2c) or <c>https://HOST:PORT</c> (TLS). Use
        /// 127.0.0.1 rather than localhost: the server binds IPv4 loopback and localhost may
        /// resolve to ::1.
        /// </summary>
        public Uri Address { get; set; } = new Uri("http://127.0.0.1:50051");

        /// <summary>
        /// REQUIRED. The HTTP/2 handler the channel runs on: YetAnotherHttpHandler
        /// (<c>Http2Only = true</c> for h2c) in Unity, <c>SocketsHttpHandler</c> in .NET. The
        /// core never creates one: Unity's default handler has no HTTP/2. TLS trust is the
        /// handler's business (see <see cref="TlsTrust"/> for SocketsHttpHandler).
        /// </summary>
        public HttpMessageHandler? HttpHandler { get; set; }

        /// <summary>
        /// Whether disposing the client disposes <see cref="HttpHandler"/> too. Default false:
        /// the caller made it and may share it between clients.
        /// </summary>
        public bool DisposeHttpHandler { get; set; }

        /// <summary>Sent as per-call metadata <c>authorization: Bearer TOKEN</c> when set (<c>protores serve --token</c>).</summary>
        public string? Token { get; set; }

        /// <summary>Deadline of each unary call (handshake, skeleton, solve); default 5 s. Streams have none.</summary>
        public TimeSpan CallDeadline { get; set; } = TimeSpan.FromSeconds(5);

        /// <summary>Backoff schedule of drag sessions whose stream broke.</summary>
        public ReconnectPolicy Reconnect { get; set; } = new ReconnectPolicy();

        /// <summary>The clock the backoff waits on; injectable for tests.</summary>
        public IClock Clock { get; set; } = SystemClock.Instance;

        /// <summary>Largest answer accepted, bytes (default 16 MiB, as the Python client).</summary>
        public int MaxReceiveMessageBytes { get; set; } = 16 << 20;
    }
}
