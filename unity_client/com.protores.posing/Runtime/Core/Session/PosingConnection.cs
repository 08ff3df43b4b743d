#nullable enable
using System;
using System.Collections.Generic;
using System.Diagnostics;
using System.Net.Http;
using System.Threading;
using System.Threading.Tasks;
using ProtoRes.Posing.Client;
using ProtoRes.Posing.Kinematics;
using ProtoRes.Posing.Retargeting;

namespace ProtoRes.Posing.Session
{
    /// <summary>
    /// The host object of one character's link to the pose service: owns the
    /// <see cref="PoseClient"/>, the current <see cref="DragSession"/> and the
    /// <see cref="Retargeter"/>, and keeps the newest retargeted answer for the main thread.
    /// </summary>
    /// <remarks>
    /// Engine-free (no UnityEngine): the HTTP/2 handler is passed in, so this class is tested
    /// with plain .NET against the real server and could live in the core.
    /// Answers arrive on pool threads; they are retargeted there (pure math) and only parked in
    /// a latest-wins slot. Transforms are written by the caller on the main thread
    /// (<see cref="TryTakePose"/>). Every instance registers in <see cref="PosingConnectionRegistry"/>
    /// so the editor can close all channels before a domain reload. A rig holds its connection
    /// through a <see cref="PosingConnectionOwner"/>, which makes, replaces and closes it.
    /// <see cref="Status"/> shows the drag session's own counters and round trip (no second copy).
    /// </remarks>
    public sealed class PosingConnection : IDisposable
    {
        private readonly object _gate = new object();
        private readonly object _retargetGate = new object();
        private readonly PoseClient _client;
        private readonly HttpMessageHandler _handler;
        private readonly JointMap _jointMap;
        private Retargeter _retargeter;
        private readonly Stopwatch _clock = Stopwatch.StartNew();
        private DragSession? _drag;
        private DragState? _dragState;
        private long _nextStamp;
        private long _storedStamp = -1;
        private RetargetedPose? _pending;
        // The latest drag session, open or ended: the status shows its own counters.
        private DragSession? _lastDrag;
        private TimeSpan? _roundTrip;
        private string? _lastError;
        private bool _disposed;
        // The options every request starts from (ReturnGlobal on, as a DragSession's default).
        private readonly DragSessionOptions _sessionOptions = new DragSessionOptions();
        // The newest answer kept, in the server's frame: a one-off solve refines from it.
        private SolvedPose? _lastSolved;

        private PosingConnection(PoseClient client, HttpMessageHandler handler, Retargeter retargeter, HumanoidRig rig, JointMap jointMap)
        {
            _client = client;
            _handler = handler;
            _retargeter = retargeter;
            _jointMap = jointMap;
            Rig = rig;
            client.ModelChanged += OnModelChanged;
        }

        /// <summary>The server's skeleton (from the handshake).</summary>
        public ServerSkeleton Skeleton => _client.Skeleton;

        /// <summary>The server's model id.</summary>
        public string ModelId => _client.Info.ModelId;

        /// <summary>Maps pins to effectors and answers to bone rotations for this character (rebuilt when the server's model changes).</summary>
        public Retargeter Retargeter
        {
            get { lock (_retargetGate) return _retargeter; }
        }

        /// <summary>The rig the retargeter maps onto.</summary>
        public HumanoidRig Rig { get; }

        /// <summary>Raised (on any thread) when an answer, an error or a state change arrives; the editor repaints on it.</summary>
        public event Action? Changed;

        /// <summary>Whether it was disposed (e.g. by <see cref="PosingConnectionRegistry.DisposeAll"/> before a domain reload).</summary>
        public bool IsDisposed
        {
            get { lock (_gate) return _disposed; }
        }

        /// <summary>Whether a drag stream is open.</summary>
        public bool IsDragging
        {
            get { lock (_gate) return _drag != null; }
        }

        /// <summary>
        /// Connects (handshake and skeleton, refusing another protocol major) over
        /// <paramref name="handler"/> (in Unity from <c>PosingHttpHandlers.Create()</c>; owned and
        /// disposed by the connection, also when connecting fails), and builds the retargeter
        /// (which checks the joint map against the server's skeleton and the rig).
        /// </summary>
        public static async Task<PosingConnection> ConnectAsync(Uri address, string? token, HttpMessageHandler handler,
            HumanoidRig rig, JointMap jointMap, CancellationToken cancellationToken = default)
        {
            PoseClient? client = null;
            try
            {
                var options = new PoseClientOptions
                {
                    Address = address,
                    HttpHandler = handler,
                    Token = string.IsNullOrEmpty(token) ? null : token,
                };
                client = await PoseClient.ConnectAsync(options, cancellationToken).ConfigureAwait(false);
                var retargeter = new Retargeter(client.Skeleton, rig, jointMap);
                var connection = new PosingConnection(client, handler, retargeter, rig, jointMap);
                PosingConnectionRegistry.Add(connection);
                return connection;
            }
            catch
            {
                client?.Dispose();
                handler.Dispose();
                throw;
            }
        }

        /// <summary>Opens a drag stream (closing one left open); the counters restart.</summary>
        public void BeginDrag()
        {
            DragSession? previous;
            DragSession session;
            lock (_gate)
            {
                ThrowIfDisposed();
                previous = _drag;
                session = _client.StartDrag(_sessionOptions);
                var state = new DragState();
                session.Answered += pose => OnAnswered(session, state, pose);
                session.Faulted += error => OnFaulted(state, error);
                _drag = session;
                _lastDrag = session;
                _dragState = state;
            }
            previous?.Dispose();
            RaiseChanged();
        }

        /// <summary>
        /// Sends the pins on the open drag stream (opening one if needed); never blocks; latest
        /// wins. Returns the request's sequence number, or 0 when there was nothing to send.
        /// The request keeps the session's default options (<see cref="DragSessionOptions.DefaultOptions"/>:
        /// <c>return_global</c> on) with <paramref name="refineIterations"/> set. Its answer carries
        /// <paramref name="requestTag"/> (<see cref="RetargetedPose.RequestTag"/>) and the pins it
        /// could not reach (<see cref="RetargetedPose.UnmetPins"/>). Throws <see cref="ArgumentException"/>
        /// for a pin <see cref="Retargeter.ToServer"/> refuses and <see cref="ArgumentOutOfRangeException"/>
        /// for <paramref name="refineIterations"/> outside -1..<see cref="SolveSettings.MaxRefineIterations"/>.
        /// </summary>
        public ulong Send(IReadOnlyList<PosingPin> pins, int refineIterations, long requestTag = 0)
        {
            var effectors = ToEffectors(pins);
            var settings = OptionsFor(refineIterations); // throws before anything opens
            if (effectors.Count == 0)
                return 0;
            if (!IsDragging || SessionIsOver())
                BeginDrag();
            lock (_gate)
            {
                ThrowIfDisposed();
                var session = _drag!;
                // Held across Send so an answer cannot be looked up before its entry exists.
                var sequence = session.Send(effectors, settings);
                var state = _dragState!;
                state.InFlight[sequence] = ++_nextStamp;
                state.Requests[sequence] = (requestTag, CopyOf(pins));
                state.LastSent = sequence;
                return sequence;
            }
        }

        // A session that failed for good (or was closed) refuses Send: a new one takes over.
        private bool SessionIsOver()
        {
            lock (_gate)
                return _drag != null && (_drag.State == ConnectionState.Failed || _drag.State == ConnectionState.Closed);
        }

        /// <summary>
        /// Ends the drag: waits up to <paramref name="waitForLastAnswer"/> for the answer to the last
        /// request (so it can be applied inside the drag's undo group), then half-closes the stream
        /// in the background. Returns whether that answer arrived. Blocks the caller at most that long.
        /// </summary>
        public bool EndDrag(TimeSpan waitForLastAnswer)
        {
            DragSession? session;
            DragState? state;
            bool answered;
            lock (_gate)
            {
                session = _drag;
                state = _dragState;
                _drag = null;
                _dragState = null;
                if (session == null || state == null)
                    return true;
                // Wait for OUR handler to have parked the answer, not just for the session to have
                // it: the session completes its waiters before it raises Answered.
                var deadline = _clock.Elapsed + waitForLastAnswer;
                while (state.Handled < state.LastSent && !state.Failed)
                {
                    var left = deadline - _clock.Elapsed;
                    if (left <= TimeSpan.Zero)
                        break;
                    Monitor.Wait(_gate, left);
                }
                answered = state.Handled >= state.LastSent;
            }
            Task.Run(async () =>
            {
                try
                {
                    await session.CompleteAsync().ConfigureAwait(false);
                }
                catch (Exception)
                {
                    // The stream is being closed anyway; an error here changes nothing for the user.
                }
                finally
                {
                    session.Dispose();
                }
            });
            RaiseChanged();
            return answered;
        }

        /// <summary>
        /// One unary solve (a pin toggled, a slider released): the answer goes to the same slot
        /// as stream answers, newest request wins. Returns false on an error (see <see cref="Status"/>).
        /// Options as <see cref="Send"/>; with refinement on, the request carries the newest answer
        /// kept as <c>current_pose</c>, so a click moves the pose as little as its pins need.
        /// Never resumes on the caller's context: an editor may await it or leave it running.
        /// </summary>
        public async Task<bool> SolveOnceAsync(IReadOnlyList<PosingPin> pins, int refineIterations,
            long requestTag = 0, CancellationToken cancellationToken = default)
        {
            var effectors = ToEffectors(pins);
            var settings = OptionsFor(refineIterations);
            if (effectors.Count == 0)
                return false;
            var sent = CopyOf(pins);
            long stamp, sentTicks;
            SolvedPose? current;
            lock (_gate)
            {
                ThrowIfDisposed();
                stamp = ++_nextStamp;
                sentTicks = _clock.ElapsedTicks;
                current = refineIterations != -1 && _lastSolved != null && _lastSolved.LocalRotations.Count == Skeleton.JointCount
                    ? _lastSolved
                    : null;
            }
            try
            {
                var pose = await _client.SolveAsync(effectors, settings, current, cancellationToken)
                    .ConfigureAwait(false);
                Store(Label(Retarget(pose), requestTag, sent), stamp, sentTicks);
                return true;
            }
            catch (Exception error) when (!(error is OperationCanceledException))
            {
                SetError(error);
                return false;
            }
        }

        /// <summary>
        /// Forgets the newest answer as the next one-off solve's <c>current_pose</c> (the editor
        /// calls it after an undo or redo, when the pose on screen is no longer that answer).
        /// </summary>
        public void ForgetCurrentPose()
        {
            lock (_gate)
                _lastSolved = null;
        }

        /// <summary>Main thread: takes the newest retargeted answer not yet taken.</summary>
        public bool TryTakePose(out RetargetedPose pose)
        {
            lock (_gate)
            {
                if (_pending == null)
                {
                    pose = null!;
                    return false;
                }
                pose = _pending;
                _pending = null;
                return true;
            }
        }

        /// <summary>A snapshot for display.</summary>
        public PosingConnectionStatus Status
        {
            get
            {
                lock (_gate)
                {
                    var state = _disposed ? ConnectionState.Closed : _drag != null ? _drag.State : ConnectionState.Connected;
                    var counters = _lastDrag?.Counters;
                    return new PosingConnectionStatus(state, _client.Info.ModelId, _roundTrip, counters, _lastError);
                }
            }
        }

        private SolveSettings OptionsFor(int refineIterations) =>
            (_sessionOptions.DefaultOptions ?? SolveSettings.Default).WithRefineIterations(refineIterations);

        private static PosingPin[] CopyOf(IReadOnlyList<PosingPin> pins)
        {
            var copy = new PosingPin[pins.Count];
            for (var i = 0; i < copy.Length; i++)
                copy[i] = pins[i];
            return copy;
        }

        // The request's tag, and which of its pins (effector i = pin i) the server could not meet.
        private static RetargetedPose Label(RetargetedPose pose, long requestTag, PosingPin[] pins)
        {
            pose.RequestTag = requestTag;
            var unmet = new List<PosingPin>(pose.UnmetEffectors.Count);
            foreach (var index in pose.UnmetEffectors)
                if (index >= 0 && index < pins.Length)
                    unmet.Add(pins[index]);
            pose.UnmetPins = unmet;
            return pose;
        }

        private List<PoseEffector> ToEffectors(IReadOnlyList<PosingPin> pins)
        {
            var effectors = new List<PoseEffector>(pins.Count);
            lock (_retargetGate)
                foreach (var pin in pins)
                    effectors.Add(_retargeter.ToServer(pin));
            return effectors;
        }

        private RetargetedPose Retarget(SolvedPose pose)
        {
            lock (_retargetGate)
                return _retargeter.Apply(pose);
        }

        // Pool thread: a reconnect found another model; its skeleton is already read.
        private void OnModelChanged(PoseServerInfo info)
        {
            try
            {
                var retargeter = new Retargeter(_client.Skeleton, Rig, _jointMap);
                lock (_retargetGate)
                    _retargeter = retargeter;
            }
            catch (ArgumentException error)
            {
                SetError(new InvalidOperationException(
                    $"the server now serves model '{info.ModelId}', whose skeleton this character's joint map does not fit: {error.Message}", error));
                return;
            }
            RaiseChanged();
        }

        private void OnAnswered(DragSession session, DragState state, SolvedPose pose)
        {
            RetargetedPose? retargeted = null;
            try
            {
                retargeted = Retarget(pose);
            }
            catch (Exception error)
            {
                SetError(error);
            }
            long stamp;
            lock (_gate)
            {
                if (!state.InFlight.TryGetValue(pose.Sequence, out stamp))
                    stamp = _nextStamp;
                // Everything up to this answer is answered, skipped or dropped: forget it (keeps the map small).
                var done = new List<ulong>();
                foreach (var sequence in state.InFlight.Keys)
                    if (sequence <= pose.Sequence)
                        done.Add(sequence);
                if (retargeted != null && state.Requests.TryGetValue(pose.Sequence, out var request))
                    Label(retargeted, request.Tag, request.Pins);
                foreach (var sequence in state.Requests.Keys)
                    if (sequence <= pose.Sequence)
                        done.Add(sequence);
                foreach (var sequence in done)
                {
                    state.InFlight.Remove(sequence);
                    state.Requests.Remove(sequence);
                }
            }
            // The session timed the round trip already (set before it raised Answered): no second clock.
            if (retargeted != null)
                Store(retargeted, stamp, session.LastRoundTrip);
            lock (_gate)
            {
                if (pose.Sequence > state.Handled)
                    state.Handled = pose.Sequence;
                Monitor.PulseAll(_gate);
            }
        }

        // A one-off solve's answer: timed from its start (there is no session to time it).
        private void Store(RetargetedPose pose, long stamp, long sentTicks) =>
            Store(pose, stamp, TimeSpan.FromSeconds((_clock.ElapsedTicks - sentTicks) / (double)Stopwatch.Frequency));

        private void Store(RetargetedPose pose, long stamp, TimeSpan? roundTrip)
        {
            lock (_gate)
            {
                if (stamp <= _storedStamp)
                    return;
                _storedStamp = stamp;
                _pending = pose;
                _lastSolved = pose.Source;
                _roundTrip = roundTrip;
                _lastError = null;
            }
            RaiseChanged();
        }

        private void OnFaulted(DragState state, Exception error)
        {
            lock (_gate)
            {
                // EndDrag must not wait for an answer that will never come.
                state.Failed = true;
                Monitor.PulseAll(_gate);
            }
            SetError(error);
        }

        private void SetError(Exception error)
        {
            var text = error is PoseServiceException ? error.Message : error.GetType().Name + ": " + error.Message;
            lock (_gate)
                _lastError = text;
            RaiseChanged();
        }

        private void RaiseChanged()
        {
            try
            {
                Changed?.Invoke();
            }
            catch (Exception)
            {
                // A subscriber's bug must not break the answer path (it runs on the stream's thread).
            }
        }

        private void ThrowIfDisposed()
        {
            if (_disposed)
                throw new ObjectDisposedException(nameof(PosingConnection));
        }

        /// <summary>Closes the drag stream and the channel (returns within about a second, even mid-stream).</summary>
        public void Dispose()
        {
            DragSession? session;
            lock (_gate)
            {
                if (_disposed)
                    return;
                _disposed = true;
                session = _drag;
                _drag = null;
                _dragState = null;
                _pending = null;
                Monitor.PulseAll(_gate);
            }
            PosingConnectionRegistry.Remove(this);
            _client.ModelChanged -= OnModelChanged;
            session?.Dispose();
            _client.Dispose();
            _handler.Dispose();
        }

        // Per drag stream: what was sent, and how far our answer handler has got.
        private sealed class DragState
        {
            public readonly Dictionary<ulong, long> InFlight = new Dictionary<ulong, long>(); // sequence -> stamp
            public readonly Dictionary<ulong, (long Tag, PosingPin[] Pins)> Requests = new Dictionary<ulong, (long Tag, PosingPin[] Pins)>();
            public ulong LastSent;
            public ulong Handled;
            public bool Failed;
        }
    }
}
