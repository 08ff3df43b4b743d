using System;
using System.Diagnostics;
using System.Net.Http;
using System.Net.Sockets;
using System.Threading;
using System.Threading.Tasks;

namespace ProtoRes.Posing.Tests.Session
{
    /// <summary>
    /// Makes HTTP/2 handlers whose TCP connections and handshakes (GetInfo calls) are counted, so a
    /// test can tell how many channels to the real server are open and how many handshakes ran.
    /// </summary>
    public sealed class ChannelCounter
    {
        private int _open;
        private int _opened;
        private int _handshakes;

        /// <summary>TCP connections open now.</summary>
        public int Open => Volatile.Read(ref _open);

        /// <summary>TCP connections ever opened.</summary>
        public int Opened => Volatile.Read(ref _opened);

        /// <summary>GetInfo calls sent (each connect starts with one).</summary>
        public int Handshakes => Volatile.Read(ref _handshakes);

        /// <summary>A fresh handler (one per connection, as the Unity layer makes them).</summary>
        public HttpMessageHandler NewHandler() => new CountingRequests(this, new SocketsHttpHandler
        {
            ConnectCallback = async (context, cancellationToken) =>
            {
                var socket = new Socket(SocketType.Stream, ProtocolType.Tcp) { NoDelay = true };
                try
                {
                    await socket.ConnectAsync(context.DnsEndPoint, cancellationToken);
                    Interlocked.Increment(ref _opened);
                    Interlocked.Increment(ref _open);
                    return new CountedStream(this, socket);
                }
                catch
                {
                    socket.Dispose();
                    throw;
                }
            },
        });

        /// <summary>Waits until <see cref="Open"/> is <paramref name="expected"/> (closing is asynchronous); returns whether it got there.</summary>
        public async Task<bool> SettlesAtAsync(int expected, TimeSpan timeout)
        {
            var clock = Stopwatch.StartNew();
            while (Open != expected)
            {
                if (clock.Elapsed > timeout)
                    return false;
                await Task.Delay(20);
            }
            // And stays there a moment (a late stale attempt would show now).
            await Task.Delay(200);
            return Open == expected;
        }

        private void Closed() => Interlocked.Decrement(ref _open);

        private sealed class CountedStream : NetworkStream
        {
            private readonly ChannelCounter _counter;
            private int _closed;

            public CountedStream(ChannelCounter counter, Socket socket) : base(socket, ownsSocket: true) => _counter = counter;

            protected override void Dispose(bool disposing)
            {
                if (Interlocked.Exchange(ref _closed, 1) == 0)
                    _counter.Closed();
                base.Dispose(disposing);
            }
        }

        private sealed class CountingRequests : DelegatingHandler
        {
            private readonly ChannelCounter _counter;

            public CountingRequests(ChannelCounter counter, HttpMessageHandler inner) : base(inner) => _counter = counter;

            protected override Task<HttpResponseMessage> SendAsync(HttpRequestMessage request, CancellationToken cancellationToken)
            {
                if (request.RequestUri != null && request.RequestUri.AbsolutePath.EndsWith("/GetInfo", StringComparison.Ordinal))
                    Interlocked.Increment(ref _counter._handshakes);
                return base.SendAsync(request, cancellationToken);
            }
        }
    }
}
