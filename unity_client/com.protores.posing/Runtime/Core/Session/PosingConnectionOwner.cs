#nullable enable
using System;
using System.Threading;
using System.Threading.Tasks;
using ProtoRes.Posing.Client;

namespace ProtoRes.Posing.Session
{
    /// <summary>
    /// The one owner of a character's <see cref="PosingConnection"/> (one per rig): connects,
    /// reconnects, disconnects and disposes, so that whoever draws or drives the character (an
    /// editor tool that Unity destroys and re-creates at will, a play-mode loop) only borrows the
    /// connection and never costs a handshake by coming and going.
    /// </summary>
    /// <remarks>
    /// <para>Attempts: each <see cref="ConnectAsync"/> that has to connect starts one attempt with
    /// its own cancellation. <see cref="Disconnect"/>, <see cref="ReconnectAsync"/> and
    /// <see cref="Dispose"/> make the attempt in flight stale: it is cancelled, and if it still
    /// completes (the handshake had already finished) it disposes the connection it made instead
    /// of installing it. So connect → disconnect → connect leaves exactly one open channel.</para>
    /// <para>Borrowing: <see cref="Borrow"/> returns a lease. When the last lease is released an
    /// idle timer starts; after <see cref="IdleTimeout"/> with no lease the connection is closed.
    /// A new lease before that cancels the timer and keeps the connection. A connection nobody
    /// ever borrowed (play mode, a script, an inspector button) stays open until
    /// <see cref="Disconnect"/>, <see cref="Dispose"/> or <see cref="PosingConnectionRegistry.DisposeAll"/>.</para>
    /// <para>Thread-safe; <see cref="Changed"/> is raised on any thread. Every live owner is known to
    /// <see cref="PosingConnectionRegistry"/>, whose <c>DisposeAll</c> (domain reload, play-mode
    /// change, quit) disconnects it, cancelling its attempt in flight.</para>
    /// </remarks>
    public sealed class PosingConnectionOwner : IDisposable
    {
        /// <summary>How long a connection stays open after its last lease is released, unless told otherwise.</summary>
        public static readonly TimeSpan DefaultIdleTimeout = TimeSpan.FromMinutes(5);

        private readonly object _gate = new object();
        private readonly Func<CancellationToken, Task<PosingConnection>> _connect;
        private readonly IClock _clock;
        private PosingConnection? _connection;
        private Attempt? _attempt;
        private CancellationTokenSource? _idle;
        private int _leases;
        private int _attempts;
        private string? _lastError;
        private bool _disposed;

        /// <summary>
        /// Makes an owner that connects with <paramref name="connect"/>, which is called
        /// synchronously on the thread that calls <see cref="ConnectAsync"/> (so it may read the
        /// rig's settings there) and must honour the token it is given.
        /// </summary>
        /// <param name="connect">Opens a connection (e.g. <see cref="PosingConnection.ConnectAsync"/>).</param>
        /// <param name="idleTimeout">How long to stay open after the last lease; default <see cref="DefaultIdleTimeout"/>.</param>
        /// <param name="clock">The idle timer's time source; default the system clock.</param>
        public PosingConnectionOwner(Func<CancellationToken, Task<PosingConnection>> connect, TimeSpan? idleTimeout = null,
            IClock? clock = null)
        {
            _connect = connect ?? throw new ArgumentNullException(nameof(connect));
            IdleTimeout = idleTimeout ?? DefaultIdleTimeout;
            if (IdleTimeout < TimeSpan.Zero)
                throw new ArgumentOutOfRangeException(nameof(idleTimeout), "the idle timeout must not be negative");
            _clock = clock ?? SystemClock.Instance;
            PosingConnectionRegistry.AddOwner(this);
        }

        /// <summary>How long a connection stays open after its last lease is released.</summary>
        public TimeSpan IdleTimeout { get; }

        /// <summary>Raised (on any thread) when a connection is installed or closed, or an attempt fails.</summary>
        public event Action? Changed;

        /// <summary>The open connection, or null (one closed behind the owner's back, e.g. by the registry, is forgotten).</summary>
        public PosingConnection? Connection
        {
            get
            {
                lock (_gate)
                {
                    if (_connection != null && _connection.IsDisposed)
                        _connection = null;
                    return _connection;
                }
            }
        }

        /// <summary>Whether an attempt is in flight.</summary>
        public bool IsConnecting
        {
            get { lock (_gate) return _attempt != null; }
        }

        /// <summary>Why the last attempt failed, or null (cleared by a new attempt; a cancelled one sets nothing).</summary>
        public string? LastError
        {
            get { lock (_gate) return _lastError; }
        }

        /// <summary>How many attempts this owner has started (each one a handshake); for display and tests.</summary>
        public int Attempts
        {
            get { lock (_gate) return _attempts; }
        }

        /// <summary>How many leases are held.</summary>
        public int Borrowers
        {
            get { lock (_gate) return _leases; }
        }

        /// <summary>Whether it was disposed.</summary>
        public bool IsDisposed
        {
            get { lock (_gate) return _disposed; }
        }

        /// <summary>
        /// The open connection, the attempt in flight, or a new attempt. A stale attempt (see the
        /// remarks) ends in <see cref="OperationCanceledException"/>; a failed one faults with the
        /// error (also in <see cref="LastError"/>). Throws <see cref="ObjectDisposedException"/> once disposed.
        /// </summary>
        public Task<PosingConnection> ConnectAsync()
        {
            Attempt attempt;
            lock (_gate)
            {
                ThrowIfDisposed();
                if (_connection != null && !_connection.IsDisposed)
                    return Task.FromResult(_connection);
                _connection = null;
                if (_attempt != null)
                    return _attempt.Completion.Task;
                attempt = new Attempt();
                _attempt = attempt;
                _attempts++;
                _lastError = null;
            }
            // Outside the lock: the factory is the caller's code, run on the caller's thread.
            _ = RunAsync(attempt);
            return attempt.Completion.Task;
        }

        /// <summary>Closes what is open (or being opened) and connects again, e.g. after the address changed.</summary>
        public Task<PosingConnection> ReconnectAsync()
        {
            Disconnect();
            return ConnectAsync();
        }

        /// <summary>
        /// Closes the connection and makes the attempt in flight stale (cancelled; it disposes what it
        /// made). The owner can connect again afterwards. Returns within about a second.
        /// </summary>
        public void Disconnect() => Close();

        // Disconnect; says whether an open connection was closed (the registry counts them).
        internal bool Close()
        {
            Attempt? attempt;
            PosingConnection? connection;
            CancellationTokenSource? idle;
            lock (_gate)
            {
                attempt = _attempt;
                _attempt = null;
                connection = _connection;
                _connection = null;
                idle = _idle;
                _idle = null;
            }
            Cancel(idle);
            if (attempt != null)
            {
                Cancel(attempt.Cancellation);
                attempt.Completion.TrySetCanceled();
            }
            connection?.Dispose();
            if (attempt != null || connection != null)
                RaiseChanged();
            return connection != null;
        }

        /// <summary>
        /// Borrows the connection: while any lease is held the idle timer does not run. Dispose the
        /// lease when done (twice is harmless); the last one released starts the idle timer.
        /// Borrowing does not connect: call <see cref="ConnectAsync"/>.
        /// </summary>
        public IDisposable Borrow()
        {
            CancellationTokenSource? idle;
            lock (_gate)
            {
                ThrowIfDisposed();
                _leases++;
                idle = _idle;
                _idle = null;
            }
            Cancel(idle);
            return new Lease(this);
        }

        private void Release()
        {
            CancellationTokenSource? idle = null;
            lock (_gate)
            {
                if (_leases > 0)
                    _leases--;
                if (_leases == 0 && !_disposed && (_connection != null || _attempt != null))
                {
                    idle = new CancellationTokenSource();
                    _idle = idle;
                }
            }
            if (idle != null)
                _ = CloseWhenIdleAsync(idle);
        }

        private async Task CloseWhenIdleAsync(CancellationTokenSource idle)
        {
            try
            {
                await _clock.Delay(IdleTimeout, idle.Token).ConfigureAwait(false);
            }
            catch (OperationCanceledException)
            {
                return;
            }
            bool stillIdle;
            lock (_gate)
                stillIdle = ReferenceEquals(_idle, idle) && _leases == 0;
            if (stillIdle)
                Disconnect();
        }

        private async Task RunAsync(Attempt attempt)
        {
            PosingConnection connection;
            try
            {
                connection = await _connect(attempt.Cancellation.Token).ConfigureAwait(false);
            }
            catch (Exception error)
            {
                bool current;
                lock (_gate)
                {
                    current = ReferenceEquals(_attempt, attempt);
                    if (current)
                    {
                        _attempt = null;
                        _lastError = error is OperationCanceledException ? null : error.Message;
                    }
                }
                attempt.Cancellation.Dispose();
                if (!current || error is OperationCanceledException)
                    attempt.Completion.TrySetCanceled();
                else
                    attempt.Completion.TrySetException(error);
                if (current)
                    RaiseChanged();
                return;
            }
            bool installed;
            lock (_gate)
            {
                installed = ReferenceEquals(_attempt, attempt) && !_disposed;
                if (installed)
                {
                    _attempt = null;
                    _connection = connection;
                }
            }
            attempt.Cancellation.Dispose();
            if (!installed)
            {
                // Stale: disconnected (or disposed) while the handshake finished. Close what it made.
                connection.Dispose();
                attempt.Completion.TrySetCanceled();
                return;
            }
            attempt.Completion.TrySetResult(connection);
            RaiseChanged();
        }

        private static void Cancel(CancellationTokenSource? source)
        {
            if (source == null)
                return;
            try
            {
                source.Cancel();
            }
            catch (ObjectDisposedException)
            {
                // the attempt already ended
            }
        }

        private void RaiseChanged()
        {
            try
            {
                Changed?.Invoke();
            }
            catch (Exception)
            {
                // A subscriber's bug must not break connecting or closing.
            }
        }

        private void ThrowIfDisposed()
        {
            if (_disposed)
                throw new ObjectDisposedException(nameof(PosingConnectionOwner));
        }

        /// <summary>Disconnects for good; later <see cref="ConnectAsync"/> and <see cref="Borrow"/> throw.</summary>
        public void Dispose()
        {
            lock (_gate)
            {
                if (_disposed)
                    return;
                _disposed = true;
            }
            PosingConnectionRegistry.RemoveOwner(this);
            Disconnect();
        }

        // One connect attempt: its cancellation and what its callers await.
        private sealed class Attempt
        {
            public readonly CancellationTokenSource Cancellation = new CancellationTokenSource();

            public readonly TaskCompletionSource<PosingConnection> Completion =
                new TaskCompletionSource<PosingConnection>(TaskCreationOptions.RunContinuationsAsynchronously);
        }

        private sealed class Lease : IDisposable
        {
            private PosingConnectionOwner? _owner;

            public Lease(PosingConnectionOwner owner) => _owner = owner;

            public void Dispose() => Interlocked.Exchange(ref _owner, null)?.Release();
        }
    }
}
