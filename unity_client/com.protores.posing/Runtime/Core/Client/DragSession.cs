#nullable enable
using System;
using System.Collections.Generic;
using System.Diagnostics;
using System.Threading;
using System.Threading.Tasks;
using Grpc.Core;
using ProtoRes.Posing.Kinematics;
using Protores.V1;

namespace ProtoRes.Posing.Client
{
    /// <summary>
    /// One live drag over <c>SolveStream</c>, latest wins. <see cref="Send"/> never blocks
    /// and holds at most ONE unsent request: a newer one replaces it (counted in
    /// <see cref="DragCounters.Dropped"/>). One writer loop feeds the stream (gRPC allows one
    /// pending write), one reader loop takes the answers. When the stream breaks
    /// (<see cref="StatusCode.Unavailable"/> or a dropped connection) the session waits out
    /// the client's <see cref="ReconnectPolicy"/>, repeats the handshake and resends the
    /// newest unanswered request. Thread-safe.
    /// <para>
    /// Accounting: every sent request ends up answered, skipped by the server (it replaced a
    /// pending one with a newer one) or dropped by the client (replaced in the slot, or
    /// written to a stream that broke unanswered while a newer one existed), so once the
    /// newest request is answered <c>Answered + Skipped + Dropped == Sent</c>.
    /// </para>
    /// <para>
    /// Threads: <see cref="Answered"/> and the other events run on pool threads, the reader's
    /// among them, so keep handlers short (copy the pose, apply it on the main thread, or
    /// just poll <see cref="Latest"/> once per frame). The stream has no deadline. While the
    /// server is away, <see cref="CompleteAsync"/> waits for the reconnect (or for the policy
    /// to give up); <see cref="Dispose"/> never waits more than a moment.
    /// </para>
    /// <para>
    /// Parts, each tested alone: <see cref="LatestWinsSlot{T}"/> (the one unsent request),
    /// <see cref="DragAccounting"/> (the counters and their invariant), <see cref="RoundTripTimer"/>,
    /// <see cref="AnswerWaiters"/> (who waits for which answer), <see cref="ConnectionStateRules"/>
    /// and <see cref="StreamReconnector"/> (backoff and handshake); this class owns the lock,
    /// the stream's reader and writer loops and the events.
    /// </para>
    /// </summary>
    public sealed class DragSession : IDisposable
    {
        private static readonly TimeSpan DisposeGrace = TimeSpan.FromMilliseconds(300);

        private readonly PoseClient _client;
        private readonly DragSessionOptions _options;
        private readonly SolveSettings _defaultSettings;
        private readonly object _gate = new object();
        private readonly CancellationTokenSource _lifetime = new CancellationTokenSource();
        private readonly AnswerWaiters _waiters = new AnswerWaiters();
        // The slot, the accounting and the timer are guarded by _gate.
        private readonly LatestWinsSlot<SolveRequest> _unsent = new LatestWinsSlot<SolveRequest>();
        private readonly DragAccounting _accounting = new DragAccounting();
        private readonly RoundTripTimer _timer = new RoundTripTimer();
        private readonly StreamReconnector _reconnector;
        private readonly Task _run;

        private SolveRequest? _lastWritten;
        private long _lastWrittenAt;
        private TaskCompletionSource<bool>? _writerWake;
        private AsyncDuplexStreamingCall<SolveRequest, SolveResponse>? _call;
        private ulong _nextSequence;
        private SolvedPose? _latest;
        // The newest answer on the current stream: sent back as current_pose (see DragSessionOptions).
        private SolvedPose? _onStream;
        private bool _completing, _disposed;
        private Exception? _failure;
        private Exception? _lastBreak;
        private ConnectionState _state = ConnectionState.Connecting;

        /// <summary>The newest answer, or null before the first.</summary>
        public SolvedPose? Latest
        {
            get { lock (_gate) return _latest; }
        }

        /// <summary>Raised on a pool thread for every answer, in order. Exceptions thrown by handlers are swallowed.</summary>
        public event Action<SolvedPose>? Answered;

        /// <summary>
        /// Raised on a pool thread for every answer to a request that was itself written (not
        /// one standing in for skipped ones), with its round trip: from <see cref="Send"/> to
        /// the answer's arrival, a reconnect's wait included.
        /// </summary>
        public event Action<SolvedPose, TimeSpan>? AnsweredWithRoundTrip;

        /// <summary>The round trip of the newest timed answer (see <see cref="AnsweredWithRoundTrip"/>), else null.</summary>
        public TimeSpan? LastRoundTrip
        {
            get { lock (_gate) return _timer.Last; }
        }

        /// <summary>Raised once, on a pool thread, when the session fails for good (see <see cref="Failure"/>).</summary>
        public event Action<Exception>? Faulted;

        /// <summary>Raised on a pool thread whenever <see cref="State"/> changes.</summary>
        public event Action<ConnectionState>? StateChanged;

        /// <summary>A consistent snapshot of the request accounting.</summary>
        public DragCounters Counters
        {
            get
            {
                lock (_gate)
                    return _accounting.Snapshot(_unsent.Count);
            }
        }

        /// <summary>Requests waiting to be written: 0 or 1, by construction.</summary>
        public int UnsentCount
        {
            get { lock (_gate) return _unsent.Count; }
        }

        /// <summary>The sequence number of the newest <see cref="Send"/>, 0 before the first.</summary>
        public ulong LastSent
        {
            get { lock (_gate) return _nextSequence; }
        }

        /// <summary>Where the session stands.</summary>
        public ConnectionState State
        {
            get { lock (_gate) return _state; }
        }

        /// <summary>Why the session failed (state <see cref="ConnectionState.Failed"/>), else null.</summary>
        public Exception? Failure
        {
            get { lock (_gate) return _failure; }
        }

        /// <summary>Why the most recent stream broke (the session then reconnected or failed); null if none did.</summary>
        public Exception? LastBreak
        {
            get { lock (_gate) return _lastBreak; }
        }

        internal DragSession(PoseClient client, DragSessionOptions options)
        {
            _client = client;
            _options = options;
            _defaultSettings = options.DefaultOptions ?? SolveSettings.Default;
            _reconnector = new StreamReconnector(client.Options.Reconnect, client.Options.Clock, client.HandshakeAgainAsync);
            _run = Task.Run(RunAsync);
        }

        /// <summary>
        /// Queues a request with the next sequence number and returns that number. Never
        /// blocks: an unsent older request is replaced (latest wins). Throws
        /// <see cref="InvalidOperationException"/> after <see cref="CompleteAsync"/>,
        /// <see cref="Dispose"/> or a failure. <paramref name="settings"/> default to the
        /// session's <see cref="DragSessionOptions.DefaultOptions"/>.
        /// </summary>
        public ulong Send(IReadOnlyList<PoseEffector> effectors, SolveSettings? settings = null)
        {
            var request = PoseClient.BuildRequest(effectors, settings ?? _defaultSettings, 0);
            TaskCompletionSource<bool>? wake;
            ulong sequence;
            lock (_gate)
            {
                if (_disposed)
                    throw new ObjectDisposedException(nameof(DragSession));
                if (_failure != null)
                    throw new InvalidOperationException("the drag session failed: " + _failure.Message, _failure);
                if (_completing)
                    throw new InvalidOperationException("Send after CompleteAsync");
                sequence = ++_nextSequence;
                request.Sequence = sequence;
                if (_options.SendCurrentPose && _onStream != null)
                    request.CurrentPose = ToCurrentPose(_onStream);
                _accounting.Sent(replacedUnsent: _unsent.Put(request, Stopwatch.GetTimestamp()));
                wake = _writerWake;
                _writerWake = null;
            }
            wake?.TrySetResult(true);
            return sequence;
        }

        /// <summary>
        /// Completes with the first answer whose sequence is at least <paramref name="sequence"/>
        /// (an answer to a newer request stands in for an older one). Throws
        /// <see cref="PoseServiceException"/> (<see cref="StatusCode.DeadlineExceeded"/>) after
        /// <paramref name="timeout"/>, the session's failure if it fails, or
        /// <see cref="OperationCanceledException"/>.
        /// </summary>
        public async Task<SolvedPose> WaitForAnswerAsync(ulong sequence, TimeSpan timeout, CancellationToken cancellationToken = default)
        {
            AnswerWaiters.Waiter waiter;
            lock (_gate)
            {
                if (_latest != null && _latest.Sequence >= sequence)
                    return _latest;
                if (_failure != null)
                    throw _failure;
                if (_disposed)
                    throw new ObjectDisposedException(nameof(DragSession));
                if (_state == ConnectionState.Closed)
                    throw new InvalidOperationException($"the session is closed; sequence {sequence} was never answered");
                waiter = _waiters.Add(sequence);
            }
            using (var timer = new CancellationTokenSource(timeout))
            using (var linked = CancellationTokenSource.CreateLinkedTokenSource(timer.Token, cancellationToken))
            using (linked.Token.Register(() => waiter.Completion.TrySetCanceled()))
            {
                try
                {
                    return await waiter.Completion.Task.ConfigureAwait(false);
                }
                catch (OperationCanceledException) when (!cancellationToken.IsCancellationRequested && timer.IsCancellationRequested)
                {
                    throw new PoseServiceException("SolveStream", StatusCode.DeadlineExceeded,
                        $"no answer for sequence {sequence} within {timeout.TotalSeconds:g} s ({Counters})");
                }
                finally
                {
                    lock (_gate)
                        _waiters.Remove(waiter);
                }
            }
        }

        /// <summary>
        /// Half-closes the stream once the unsent request (if any) is written, and waits until
        /// the server has answered the newest request and ended the stream. Throws the
        /// session's failure, if it fails meanwhile.
        /// </summary>
        public async Task CompleteAsync()
        {
            TaskCompletionSource<bool>? wake;
            lock (_gate)
            {
                if (_disposed)
                    throw new ObjectDisposedException(nameof(DragSession));
                _completing = true;
                wake = _writerWake;
                _writerWake = null;
            }
            wake?.TrySetResult(true);
            await _run.ConfigureAwait(false);
            var failure = Failure;
            if (failure != null)
                throw failure;
        }

        /// <summary>
        /// Cancels the stream and returns promptly (well within a second) even mid-stream;
        /// waiters get <see cref="ObjectDisposedException"/>. Raises no <see cref="Faulted"/>.
        /// </summary>
        public void Dispose()
        {
            AsyncDuplexStreamingCall<SolveRequest, SolveResponse>? call;
            AnswerWaiters.Waiter[] waiters;
            TaskCompletionSource<bool>? wake;
            lock (_gate)
            {
                if (_disposed)
                    return;
                _disposed = true;
                call = _call;
                _call = null;
                waiters = _waiters.TakeAll();
                wake = _writerWake;
                _writerWake = null;
            }
            _lifetime.Cancel();
            wake?.TrySetCanceled();
            try
            {
                call?.Dispose();
            }
            catch (Exception)
            {
                // the call is being torn down anyway
            }
            foreach (var waiter in waiters)
                waiter.Completion.TrySetException(new ObjectDisposedException(nameof(DragSession)));
            SetState(ConnectionState.Closed);
            _client.Forget(this);
            // Give the loops a moment to finish so nothing outlives the session for long;
            // bounded, so Dispose never hangs on a stuck transport.
            try
            {
                _run.Wait(DisposeGrace);
            }
            catch (AggregateException)
            {
                // RunAsync catches its own failures; nothing to report here
            }
        }

        // ------------------------------------------------------------------ the loops

        private async Task RunAsync()
        {
            var token = _lifetime.Token;
            try
            {
                while (!token.IsCancellationRequested)
                {
                    var outcome = await RunOneStreamAsync(token).ConfigureAwait(false);
                    if (outcome == null)
                    {
                        SetState(ConnectionState.Closed);
                        return;
                    }
                    if (token.IsCancellationRequested)
                        return;
                    lock (_gate)
                        _lastBreak = outcome;
                    if (!_options.Reconnect || !_client.Options.Reconnect.Enabled || !StreamBreaks.IsReconnectable(outcome))
                    {
                        Fail(outcome);
                        return;
                    }
                    RequeueAfterBreak();
                    var failure = await ReconnectAsync(outcome, token).ConfigureAwait(false);
                    if (failure != null)
                    {
                        Fail(failure);
                        return;
                    }
                }
            }
            catch (OperationCanceledException) when (token.IsCancellationRequested)
            {
                // disposed
            }
            catch (Exception error) when (!token.IsCancellationRequested)
            {
                Fail(error);
            }
            catch (Exception)
            {
                // disposed mid-call: whatever the call threw is moot
            }
        }

        private static CurrentPose ToCurrentPose(SolvedPose pose)
        {
            var message = new CurrentPose();
            message.RootPosition.Add(pose.RootPosition.X);
            message.RootPosition.Add(pose.RootPosition.Y);
            message.RootPosition.Add(pose.RootPosition.Z);
            foreach (var q in pose.LocalRotations)
            {
                message.LocalRotations.Add(q.X);
                message.LocalRotations.Add(q.Y);
                message.LocalRotations.Add(q.Z);
                message.LocalRotations.Add(q.W);
            }
            return message;
        }

        /// <summary>One stream's life: null when it ended after our half-close, else why it broke.</summary>
        private async Task<PoseServiceException?> RunOneStreamAsync(CancellationToken token)
        {
            AsyncDuplexStreamingCall<SolveRequest, SolveResponse> call;
            lock (_gate)
            {
                token.ThrowIfCancellationRequested();
                call = _client.Stub.SolveStream(_client.Headers, null, token);
                _call = call;
                _accounting.StreamStarted();
                _lastWritten = null;
                _onStream = null;
            }
            _ = call.ResponseHeadersAsync.ContinueWith(t =>
            {
                if (t.Status == TaskStatus.RanToCompletion)
                    MarkConnected();
                else
                    _ = t.Exception; // observed: the reader reports the failure
            }, CancellationToken.None, TaskContinuationOptions.ExecuteSynchronously, TaskScheduler.Default);

            using (var streamEnd = CancellationTokenSource.CreateLinkedTokenSource(token))
            {
                var writer = Task.Run(() => WriteLoopAsync(call, streamEnd.Token));
                PoseServiceException? outcome = null;
                try
                {
                    while (await call.ResponseStream.MoveNext(token).ConfigureAwait(false))
                        OnAnswer(call.ResponseStream.Current);
                    bool completing;
                    lock (_gate)
                        completing = _completing;
                    if (!completing)
                        outcome = new PoseServiceException("SolveStream", StatusCode.Unavailable,
                            "the server ended the stream without being asked to");
                }
                catch (RpcException error) when (!token.IsCancellationRequested)
                {
                    outcome = PoseServiceException.FromRpc("SolveStream", error);
                }
                catch (Exception error) when (!token.IsCancellationRequested && StreamBreaks.IsTransportError(error))
                {
                    outcome = new PoseServiceException("SolveStream", StatusCode.Unavailable, error.Message, error);
                }
                finally
                {
                    streamEnd.Cancel();
                    try
                    {
                        await writer.ConfigureAwait(false);
                    }
                    catch (Exception)
                    {
                        // the writer's failures show up on the reader side
                    }
                    lock (_gate)
                        if (ReferenceEquals(_call, call))
                            _call = null;
                    call.Dispose();
                }
                token.ThrowIfCancellationRequested();
                return outcome;
            }
        }

        private async Task WriteLoopAsync(AsyncDuplexStreamingCall<SolveRequest, SolveResponse> call, CancellationToken token)
        {
            while (true)
            {
                SolveRequest? next = null;
                var complete = false;
                TaskCompletionSource<bool>? wake = null;
                lock (_gate)
                {
                    if (token.IsCancellationRequested)
                        return;
                    if (_unsent.TryTake(out var taken, out var sentAt))
                    {
                        next = taken;
                        _lastWritten = next;
                        _lastWrittenAt = sentAt;
                        _timer.Written(next.Sequence, sentAt);
                        _accounting.Written();
                    }
                    else if (_completing)
                    {
                        complete = true;
                    }
                    else
                    {
                        wake = new TaskCompletionSource<bool>(TaskCreationOptions.RunContinuationsAsynchronously);
                        _writerWake = wake;
                    }
                }
                if (next != null)
                {
                    await call.RequestStream.WriteAsync(next).ConfigureAwait(false);
                    continue;
                }
                if (complete)
                {
                    await call.RequestStream.CompleteAsync().ConfigureAwait(false);
                    return;
                }
                using (token.Register(() => wake!.TrySetCanceled()))
                {
                    try
                    {
                        await wake!.Task.ConfigureAwait(false);
                    }
                    catch (OperationCanceledException)
                    {
                        lock (_gate)
                            if (ReferenceEquals(_writerWake, wake))
                                _writerWake = null;
                        return;
                    }
                }
            }
        }

        private void OnAnswer(SolveResponse response)
        {
            var pose = SolvedPose.FromMessage(response);
            var arrived = Stopwatch.GetTimestamp();
            List<AnswerWaiters.Waiter>? ready;
            var connected = false;
            TimeSpan? roundTrip = null;
            lock (_gate)
            {
                if (_disposed)
                    return;
                roundTrip = _timer.Answered(pose.Sequence, arrived);
                _accounting.Answered(response.Skipped);
                _reconnector.ResetAttempts();
                if (_latest == null || pose.Sequence >= _latest.Sequence)
                    _latest = pose;
                if (_onStream == null || pose.Sequence >= _onStream.Sequence)
                    _onStream = pose;
                ready = _waiters.TakeSatisfiedBy(pose.Sequence);
                connected = _state == ConnectionState.Connecting;
            }
            if (connected)
                SetState(ConnectionState.Connected);
            if (ready != null)
                foreach (var waiter in ready)
                    waiter.Completion.TrySetResult(pose);
            try
            {
                Answered?.Invoke(pose);
                if (roundTrip.HasValue)
                    AnsweredWithRoundTrip?.Invoke(pose, roundTrip.Value);
            }
            catch (Exception)
            {
                // a handler's bug must not break the stream
            }
        }

        /// <summary>After a break: requests written but neither answered nor skipped are dropped,
        /// except the newest, which goes back into the slot unless a newer one waits there.</summary>
        private void RequeueAfterBreak()
        {
            lock (_gate)
            {
                var newest = _lastWritten;
                var canResend = _unsent.Count == 0 && newest != null && (_latest == null || _latest.Sequence < newest.Sequence);
                if (_accounting.SettleBreak(canResend))
                    _unsent.PutBackIfEmpty(newest!, _lastWrittenAt);
                _lastWritten = null;
            }
        }

        /// <summary>Backoff and handshake until the server is back: null on success, else the reason to give up.</summary>
        private async Task<Exception?> ReconnectAsync(Exception cause, CancellationToken token)
        {
            SetState(ConnectionState.Reconnecting);
            var failure = await _reconnector.RunAsync(cause, token).ConfigureAwait(false);
            if (failure != null)
                return failure;
            lock (_gate)
                _accounting.Reconnected();
            SetState(ConnectionState.Connected);
            return null;
        }

        private void MarkConnected()
        {
            bool changed;
            lock (_gate)
                changed = _state == ConnectionState.Connecting;
            if (changed)
                SetState(ConnectionState.Connected);
        }

        private void SetState(ConnectionState state)
        {
            lock (_gate)
            {
                if (!ConnectionStateRules.Moves(_state, state, _disposed))
                    return;
                _state = state;
            }
            RaiseStateChanged(state);
        }

        private void RaiseStateChanged(ConnectionState state)
        {
            var handlers = StateChanged;
            if (handlers == null)
                return;
            try
            {
                handlers(state);
            }
            catch (Exception)
            {
                // a handler's bug must not break the session
            }
        }

        private void Fail(Exception error)
        {
            AnswerWaiters.Waiter[] waiters;
            lock (_gate)
            {
                if (_disposed || _failure != null)
                    return;
                _failure = error;
                _state = ConnectionState.Failed;
                waiters = _waiters.TakeAll();
            }
            foreach (var waiter in waiters)
                waiter.Completion.TrySetException(error);
            RaiseStateChanged(ConnectionState.Failed);
            var handlers = Faulted;
            if (handlers != null)
            {
                try
                {
                    handlers(error);
                }
                catch (Exception)
                {
                    // a handler's bug must not hide the failure
                }
            }
        }
    }
}
