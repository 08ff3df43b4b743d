using System;
using System.Collections.Generic;
using System.Net;
using System.Net.Sockets;
using System.Threading;
using System.Threading.Tasks;

namespace ProtoRes.Posing.Tests.Client
{
    /// <summary>
    /// A loopback TCP proxy in front of a server that can stop reading from its clients
    /// (<see cref="Stall"/>): the client's writes then back up as on a stalled network, while
    /// the connection stays open.
    /// </summary>
    public sealed class StallingTcpProxy : IDisposable
    {
        private readonly TcpListener _listener;
        private readonly IPEndPoint _upstream;
        private readonly CancellationTokenSource _stop = new CancellationTokenSource();
        private readonly List<TcpClient> _sockets = new List<TcpClient>();
        private readonly TaskCompletionSource<bool> _resume = new TaskCompletionSource<bool>(TaskCreationOptions.RunContinuationsAsynchronously);
        private volatile bool _stalled;

        /// <summary>Listens on a free loopback port and forwards to <paramref name="upstreamPort"/>.</summary>
        public StallingTcpProxy(int upstreamPort)
        {
            _upstream = new IPEndPoint(IPAddress.Loopback, upstreamPort);
            _listener = new TcpListener(IPAddress.Loopback, 0);
            _listener.Start();
            Port = ((IPEndPoint)_listener.LocalEndpoint).Port;
            _ = Task.Run(AcceptLoopAsync);
        }

        /// <summary>The proxy's port.</summary>
        public int Port { get; }

        /// <summary>"http://127.0.0.1:PORT".</summary>
        public Uri Uri => new Uri("http://127.0.0.1:" + Port);

        /// <summary>Bytes taken from clients so far.</summary>
        public long BytesFromClients => Interlocked.Read(ref _bytesFromClients);

        private long _bytesFromClients;

        /// <summary>Stop reading from clients (forwarding to them goes on).</summary>
        public void Stall() => _stalled = true;

        private async Task AcceptLoopAsync()
        {
            while (!_stop.IsCancellationRequested)
            {
                TcpClient client;
                try
                {
                    client = await _listener.AcceptTcpClientAsync(_stop.Token);
                }
                catch (Exception)
                {
                    return;
                }
                // Small buffers on the client side, so a stall backs up within a few writes.
                client.ReceiveBufferSize = 4096;
                var server = new TcpClient();
                try
                {
                    await server.ConnectAsync(_upstream, _stop.Token);
                }
                catch (Exception)
                {
                    client.Dispose();
                    server.Dispose();
                    continue;
                }
                lock (_sockets)
                {
                    _sockets.Add(client);
                    _sockets.Add(server);
                }
                _ = PumpAsync(client.GetStream(), server.GetStream(), fromClient: true);
                _ = PumpAsync(server.GetStream(), client.GetStream(), fromClient: false);
            }
        }

        private async Task PumpAsync(NetworkStream from, NetworkStream to, bool fromClient)
        {
            var buffer = new byte[16 * 1024];
            try
            {
                while (true)
                {
                    if (fromClient && _stalled)
                        await _resume.Task.WaitAsync(_stop.Token); // never resumes: stalled for good
                    var read = await from.ReadAsync(buffer, _stop.Token);
                    if (read == 0)
                        break;
                    if (fromClient)
                        Interlocked.Add(ref _bytesFromClients, read);
                    await to.WriteAsync(buffer.AsMemory(0, read), _stop.Token);
                }
            }
            catch (Exception)
            {
                // closed
            }
            try
            {
                to.Socket.Shutdown(SocketShutdown.Send);
            }
            catch (Exception)
            {
                // already gone
            }
        }

        /// <inheritdoc />
        public void Dispose()
        {
            _stop.Cancel();
            _listener.Stop();
            lock (_sockets)
            {
                foreach (var socket in _sockets)
                    socket.Dispose();
                _sockets.Clear();
            }
        }
    }
}
