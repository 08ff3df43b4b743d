#nullable enable
using System;
using System.Collections.Generic;
using System.Net.Http;
using System.Threading;
using System.Threading.Tasks;
using Grpc.Core;
using Grpc.Net.Client;
using ProtoRes.Posing.Kinematics;
using Protores.V1;

namespace ProtoRes.Posing.Client
{
    /// <summary>
    /// A connection to a <c>protores serve</c> pose server: the handshake, the skeleton,
    /// unary solves and live-drag sessions. Thread-safe. Disposing it disposes its channel
    /// and every <see cref="DragSession"/> it started (and the handler only when
    /// <see cref="PoseClientOptions.DisposeHttpHandler"/> says so).
    /// </summary>
    public sealed class PoseClient : IDisposable
    {
        private readonly GrpcChannel _channel;
        private readonly HttpMessageHandler _handler;
        private readonly Metadata? _headers;
        private readonly object _gate = new object();
        private readonly List<DragSession> _sessions = new List<DragSession>();
        private volatile ServerModel _model;
        private long _sequence;
        private bool _disposed;

        /// <summary>The options the client was made with (do not change them afterwards).</summary>
        public PoseClientOptions Options { get; }

        /// <summary>The server's answer to the latest handshake.</summary>
        public PoseServerInfo Info => _model.Info;

        /// <summary>The served model's skeleton (read again when a reconnect finds another model).</summary>
        public ServerSkeleton Skeleton => _model.Skeleton;

        /// <summary>
        /// Raised (on a pool thread) when a reconnect's handshake finds another <c>model_id</c>;
        /// <see cref="Info"/> and <see cref="Skeleton"/> are already the new ones.
        /// </summary>
        public event Action<PoseServerInfo>? ModelChanged;

        internal PoseService.PoseServiceClient Stub { get; }

        private PoseClient(PoseClientOptions options, GrpcChannel channel, HttpMessageHandler handler, ServerModel model)
        {
            Options = options;
            _channel = channel;
            _handler = handler;
            _model = model;
            Stub = new PoseService.PoseServiceClient(channel);
            _headers = MakeHeaders(options.Token);
            PoseClientRegistry.Add(this);
        }

        /// <summary>
        /// Opens a channel over <see cref="PoseClientOptions.HttpHandler"/>, handshakes with
        /// <c>GetInfo</c> (refusing another protocol major with <see cref="ProtocolMismatchException"/>)
        /// and reads the skeleton. Call failures throw <see cref="PoseServiceException"/>.
        /// </summary>
        public static async Task<PoseClient> ConnectAsync(PoseClientOptions options, CancellationToken cancellationToken = default)
        {
            if (options == null)
                throw new ArgumentNullException(nameof(options));
            var handler = CheckOptions(options);
            var channel = GrpcChannel.ForAddress(options.Address, new GrpcChannelOptions
            {
                HttpHandler = options.DisposeHttpHandler ? handler : new KeepHandlerAlive(handler),
                MaxReceiveMessageSize = options.MaxReceiveMessageBytes,
            });
            try
            {
                var stub = new PoseService.PoseServiceClient(channel);
                var headers = MakeHeaders(options.Token);
                var info = await GetInfoAsync(stub, headers, options, cancellationToken).ConfigureAwait(false);
                var skeleton = await GetSkeletonAsync(stub, headers, options, cancellationToken).ConfigureAwait(false);
                return new PoseClient(options, channel, handler, new ServerModel(info, skeleton));
            }
            catch
            {
                channel.Dispose();
                if (options.DisposeHttpHandler)
                    handler.Dispose();
                throw;
            }
        }

        /// <summary>
        /// Solves one pose. <paramref name="settings"/> default to <see cref="SolveSettings.Default"/>
        /// (world positions on, the server's default refinement). Honours
        /// <see cref="PoseClientOptions.CallDeadline"/> (<see cref="StatusCode.DeadlineExceeded"/>)
        /// and <paramref name="cancellationToken"/> (<see cref="OperationCanceledException"/>).
        /// </summary>
        public Task<SolvedPose> SolveAsync(IReadOnlyList<PoseEffector> effectors, SolveSettings? settings = null,
            CancellationToken cancellationToken = default) =>
            SolveAsync(effectors, settings, null, cancellationToken);

        /// <summary>
        /// Solves one pose, refined from <paramref name="currentPose"/> (sent as <c>current_pose</c>;
        /// null sends none) so the answer moves the pose as little as its effectors need; the
        /// server ignores it when refinement is off. Otherwise as
        /// <see cref="SolveAsync(IReadOnlyList{PoseEffector}, SolveSettings?, CancellationToken)"/>.
        /// </summary>
        public async Task<SolvedPose> SolveAsync(IReadOnlyList<PoseEffector> effectors, SolveSettings? settings,
            SolvedPose? currentPose, CancellationToken cancellationToken = default)
        {
            ThrowIfDisposed();
            var request = BuildRequest(effectors, settings ?? SolveSettings.Default,
                (ulong)Interlocked.Increment(ref _sequence));
            if (currentPose != null)
                request.CurrentPose = currentPose.ToCurrentPose();
            try
            {
                var response = await Stub.SolveAsync(request, _headers, Deadline(), cancellationToken).ConfigureAwait(false);
                return SolvedPose.FromMessage(response);
            }
            catch (RpcException error) when (cancellationToken.IsCancellationRequested)
            {
                // The caller cancelled: that is not a server status.
                throw new OperationCanceledException("the call was cancelled", error, cancellationToken);
            }
            catch (RpcException error)
            {
                throw PoseServiceException.FromRpc("Solve", error);
            }
        }

        /// <summary>Opens a live-drag session (one <c>SolveStream</c>, latest wins).</summary>
        public DragSession StartDrag(DragSessionOptions? options = null)
        {
            lock (_gate)
            {
                ThrowIfDisposed();
                var session = new DragSession(this, options ?? new DragSessionOptions());
                _sessions.Add(session);
                return session;
            }
        }

        /// <summary>Disposes every session, then the channel (and the handler if owned).</summary>
        public void Dispose()
        {
            DragSession[] sessions;
            lock (_gate)
            {
                if (_disposed)
                    return;
                _disposed = true;
                sessions = _sessions.ToArray();
                _sessions.Clear();
            }
            PoseClientRegistry.Remove(this);
            foreach (var session in sessions)
                session.Dispose();
            _channel.Dispose();
            if (Options.DisposeHttpHandler)
                _handler.Dispose();
        }

        internal Metadata? Headers => _headers;

        internal DateTime Deadline() => DateTime.UtcNow + Options.CallDeadline;

        internal void Forget(DragSession session)
        {
            lock (_gate)
                _sessions.Remove(session);
        }

        /// <summary>Repeats the handshake; re-reads the skeleton when the model changed.</summary>
        internal async Task HandshakeAgainAsync(CancellationToken cancellationToken)
        {
            var info = await GetInfoAsync(Stub, _headers, Options, cancellationToken).ConfigureAwait(false);
            var old = _model;
            if (info.ModelId == old.Info.ModelId)
            {
                _model = new ServerModel(info, old.Skeleton);
                return;
            }
            var skeleton = await GetSkeletonAsync(Stub, _headers, Options, cancellationToken).ConfigureAwait(false);
            _model = new ServerModel(info, skeleton);
            ModelChanged?.Invoke(info);
        }

        internal static SolveRequest BuildRequest(IReadOnlyList<PoseEffector> effectors, SolveSettings settings, ulong sequence)
        {
            if (effectors == null)
                throw new ArgumentNullException(nameof(effectors));
            var request = new SolveRequest { Sequence = sequence, Options = settings.ToMessage() };
            for (var i = 0; i < effectors.Count; i++)
            {
                if (effectors[i] == null)
                    throw new ArgumentException($"effectors[{i}] is null", nameof(effectors));
                request.Effectors.Add(effectors[i].ToMessage());
            }
            return request;
        }

        private static async Task<PoseServerInfo> GetInfoAsync(PoseService.PoseServiceClient stub, Metadata? headers,
            PoseClientOptions options, CancellationToken cancellationToken)
        {
            ServerInfo info;
            try
            {
                info = await stub.GetInfoAsync(new GetInfoRequest(), headers, DateTime.UtcNow + options.CallDeadline,
                    cancellationToken).ConfigureAwait(false);
            }
            catch (RpcException error) when (cancellationToken.IsCancellationRequested)
            {
                // The caller cancelled: that is not a server status.
                throw new OperationCanceledException("the call was cancelled", error, cancellationToken);
            }
            catch (RpcException error)
            {
                throw new PoseServiceException("GetInfo", error.StatusCode, error.Status.Detail,
                    options.Address.ToString(), error);
            }
            var read = PoseServerInfo.FromMessage(info);
            ProtocolHandshake.Check(read, options.Address.ToString());
            return read;
        }

        private static async Task<ServerSkeleton> GetSkeletonAsync(PoseService.PoseServiceClient stub, Metadata? headers,
            PoseClientOptions options, CancellationToken cancellationToken)
        {
            try
            {
                var message = await stub.GetSkeletonAsync(new GetSkeletonRequest(), headers,
                    DateTime.UtcNow + options.CallDeadline, cancellationToken).ConfigureAwait(false);
                return ServerSkeleton.FromMessage(message);
            }
            catch (RpcException error) when (cancellationToken.IsCancellationRequested)
            {
                // The caller cancelled: that is not a server status.
                throw new OperationCanceledException("the call was cancelled", error, cancellationToken);
            }
            catch (RpcException error)
            {
                throw PoseServiceException.FromRpc("GetSkeleton", error);
            }
        }

        private static HttpMessageHandler CheckOptions(PoseClientOptions options)
        {
            if (options.HttpHandler == null)
                throw new ArgumentException(
                    "PoseClientOptions.HttpHandler is required: pass an HTTP/2-capable handler " +
                    "(YetAnotherHttpHandler with Http2Only = true in Unity, SocketsHttpHandler in .NET)",
                    nameof(options));
            if (options.Address == null || !options.Address.IsAbsoluteUri ||
                (options.Address.Scheme != Uri.UriSchemeHttp && options.Address.Scheme != Uri.UriSchemeHttps))
                throw new ArgumentException(
                    $"PoseClientOptions.Address must be an absolute http:// or https:// URI, got '{options.Address}'",
                    nameof(options));
            if (options.CallDeadline <= TimeSpan.Zero)
                throw new ArgumentException($"PoseClientOptions.CallDeadline must be positive, got {options.CallDeadline}",
                    nameof(options));
            if (options.Reconnect == null)
                throw new ArgumentException("PoseClientOptions.Reconnect must not be null", nameof(options));
            if (options.Clock == null)
                throw new ArgumentException("PoseClientOptions.Clock must not be null", nameof(options));
            if (options.Token != null && (options.Token.Length == 0 || ContainsWhitespace(options.Token)))
                throw new ArgumentException("PoseClientOptions.Token must be non-empty and contain no whitespace",
                    nameof(options));
            options.Reconnect.Validate();
            return options.HttpHandler;
        }

        private static bool ContainsWhitespace(string text)
        {
            foreach (var c in text)
                if (char.IsWhiteSpace(c))
                    return true;
            return false;
        }

        private static Metadata? MakeHeaders(string? token) =>
            token == null ? null : new Metadata { { "authorization", "Bearer " + token } };

        private void ThrowIfDisposed()
        {
            if (_disposed)
                throw new ObjectDisposedException(nameof(PoseClient));
        }

        /// <summary>The handshake's answer and the skeleton, swapped together.</summary>
        private sealed class ServerModel
        {
            public ServerModel(PoseServerInfo info, ServerSkeleton skeleton)
            {
                Info = info;
                Skeleton = skeleton;
            }

            public PoseServerInfo Info { get; }

            public ServerSkeleton Skeleton { get; }
        }

        /// <summary>Lets the channel dispose its handler chain without disposing the caller's handler.</summary>
        private sealed class KeepHandlerAlive : DelegatingHandler
        {
            public KeepHandlerAlive(HttpMessageHandler inner) : base(inner)
            {
            }

            protected override void Dispose(bool disposing)
            {
                // Deliberately not base.Dispose: that would dispose the inner (caller's) handler.
            }
        }
    }
}
