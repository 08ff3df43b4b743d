#nullable enable
using System;
using System.Collections.Generic;
using System.Threading.Tasks;
using ProtoRes.Posing.Session;
using ProtoRes.Posing.Retargeting;
using UnityEngine;

namespace ProtoRes.Posing.Unity
{
    /// <summary>
    /// Poses a Humanoid character with the ProtoRes pose service: holds the pins (serialized, so
    /// Undo covers them), the joint-map overrides and the "exact" switch, builds the
    /// <see cref="HumanoidRigBinding"/> from the avatar's rest pose, and owns the connection through
    /// its <see cref="PosingConnectionOwner"/>. In the editor the ProtoRes Posing tool drives it
    /// (and writes bones through Undo), borrowing the connection: Unity destroys and re-creates the
    /// tool on every selection change, and that costs no handshake. In play mode it streams
    /// whenever pin targets move and re-applies the newest pose in LateUpdate, after the Animator.
    /// </summary>
    /// <remarks>
    /// <c>[ExecuteAlways]</c> so that OnDisable and OnDestroy also run in edit mode: disabling or
    /// deleting the rig (or closing its scene) then closes its connection at once. Its play-mode
    /// methods check <c>Application.IsPlaying(this)</c> (false for edit-mode objects, and for a
    /// prefab being edited, even while the editor plays).
    /// </remarks>
    [ExecuteAlways]
    [RequireComponent(typeof(Animator))]
    [DisallowMultipleComponent]
    [AddComponentMenu("ProtoRes/ProtoRes Posing Rig")]
    public sealed class ProtoResPosingRig : MonoBehaviour
    {
        [SerializeField]
        [Tooltip("Empty = Project Settings › ProtoRes Posing (default http://127.0.0.1:50051).")]
        private string serverAddress = "";

        [SerializeField]
        [Tooltip("Replace entries of the default CMU → Humanoid joint map.")]
        private List<JointMapOverride> jointMapOverrides = new List<JointMapOverride>();

        [SerializeField]
        private List<PosingPinData> pins = new List<PosingPinData>();

        [SerializeField]
        [Tooltip("Refine the network's answer so strict pins are met exactly, and each drag step from the pose on screen (on by default: a few ms more per answer).")]
        private bool exact = true;

        [SerializeField]
        [Range(1, 100)]
        [Tooltip("Refinement budget (iterations) when Exact is on; most answers need 3-4.")]
        private int exactIterations = 30;

        [SerializeField]
        [Tooltip("Play mode: connect on start and stream whenever a pin's target Transform moves.")]
        private bool followTargetsInPlayMode = true;

        private Animator? _animator;
        private HumanoidRigBinding? _binding;
        private PosingConnectionOwner? _owner;
        private string? _token;
        private string? _refusal;
        private RetargetedPose? _lastPose;
        private PosingConnection? _playModeSentOn;
        private Retargeter? _drivenTransformsFor;
        private List<Transform>? _drivenTransforms;
        private HashSet<string>? _jointBones;
        private HashSet<string>? _pointBones;
        private readonly List<Vector3> _lastTargetPositions = new List<Vector3>();
        private readonly List<Quaternion> _lastTargetRotations = new List<Quaternion>();

        /// <summary>The character's Animator (must be Humanoid).</summary>
        public Animator Animator => _animator != null ? _animator : _animator = GetComponent<Animator>();

        /// <summary>The pins; change them after <c>Undo.RecordObject(rig, …)</c> in the editor.</summary>
        public List<PosingPinData> Pins => pins;

        /// <summary>The joint-map overrides.</summary>
        public List<JointMapOverride> JointMapOverrides => jointMapOverrides;

        /// <summary>The per-component address; empty = <see cref="PosingServerDefaults.Address"/>.</summary>
        public string ServerAddress
        {
            get => serverAddress;
            set => serverAddress = value ?? "";
        }

        /// <summary>Exact switch: refinement on.</summary>
        public bool Exact
        {
            get => exact;
            set => exact = value;
        }

        /// <summary>Refinement iterations used when <see cref="Exact"/> is on.</summary>
        public int ExactIterations
        {
            get => exactIterations;
            set => exactIterations = Math.Max(1, value);
        }

        /// <summary>What goes in SolveOptions.refine_iterations: N when exact, -1 (off) otherwise.</summary>
        public int RefineIterations => exact ? Math.Max(1, exactIterations) : -1;

        /// <summary>The address this rig connects to.</summary>
        public Uri EffectiveServerAddress =>
            PosingServerDefaults.ParseAddress(string.IsNullOrWhiteSpace(serverAddress) ? PosingServerDefaults.Address : serverAddress);

        /// <summary>The bound rig, built on first use (and rebuilt by <see cref="Rebind"/>).</summary>
        public HumanoidRigBinding Binding => _binding ??= HumanoidRigBuilder.Build(Animator);

        /// <summary>
        /// The owner of this rig's connection (made on first use; lives as long as the component).
        /// Borrow it (<see cref="PosingConnectionOwner.Borrow"/>) while showing or driving the rig.
        /// </summary>
        public PosingConnectionOwner ConnectionOwner
        {
            get
            {
                if (_owner == null || _owner.IsDisposed)
                    _owner = new PosingConnectionOwner(OpenConnectionAsync);
                return _owner;
            }
        }

        /// <summary>The open connection, or null (one closed behind our back, e.g. by a domain reload, is forgotten).</summary>
        public PosingConnection? Connection => _owner?.Connection;

        /// <summary>Whether a connection attempt is under way.</summary>
        public bool IsConnecting => _owner != null && _owner.IsConnecting;

        /// <summary>Why the last connection attempt failed or was refused, or null.</summary>
        public string? ConnectionError => _refusal ?? _owner?.LastError;

        /// <summary>Rebuilds the rig from the avatar (after changing the avatar or the hierarchy); disconnects.</summary>
        public void Rebind()
        {
            Disconnect();
            _binding = null;
            _jointBones = _pointBones = null;
        }

        /// <summary>
        /// Whether the joint map lets this bone carry a pin of this kind: any kind on a bone a
        /// server joint drives, position only on a point entry (the toes), none elsewhere.
        /// </summary>
        public bool CanPin(HumanBodyBones bone, PinKind kind)
        {
            if (_jointBones == null || _pointBones == null)
            {
                var map = BuildJointMap();
                _jointBones = new HashSet<string>(map.Bones.Values, StringComparer.Ordinal);
                _pointBones = new HashSet<string>(map.Points.Values, StringComparer.Ordinal);
            }
            var name = bone.ToString();
            return _jointBones.Contains(name) || (kind == PinKind.Position && _pointBones.Contains(name));
        }

        private void OnValidate()
        {
            // The inspector changed the overrides: recompute what can be pinned.
            _jointBones = _pointBones = null;
        }

        /// <summary>The default joint map with this component's overrides applied (the retargeter checks it on connect).</summary>
        public JointMap BuildJointMap()
        {
            var map = JointMap.CmuDefault; // a fresh copy each time
            foreach (var entry in jointMapOverrides)
            {
                if (string.IsNullOrWhiteSpace(entry.serverJoint))
                    continue;
                if (entry.unmapped)
                    map.Remove(entry.serverJoint.Trim());
                else
                    map.Map(entry.serverJoint.Trim(), entry.bone.ToString());
            }
            return map;
        }

        /// <summary>
        /// The open connection, the attempt under way, or a new attempt (see
        /// <see cref="PosingConnectionOwner.ConnectAsync"/>). Call it on the main thread; awaiting it
        /// there resumes there. Refused (a faulted task) while the component is disabled or its
        /// GameObject inactive; disabling it while connecting closes what the attempt made.
        /// </summary>
        public Task<PosingConnection> ConnectAsync(string? token = null)
        {
            // Not isActiveAndEnabled: that is only true in edit mode for [ExecuteAlways] scripts,
            // and enabled/activeInHierarchy mean the same in both modes.
            if (!enabled || !gameObject.activeInHierarchy)
            {
                _refusal = "the rig is disabled (or its GameObject inactive): enable it to connect";
                return Task.FromException<PosingConnection>(new InvalidOperationException(_refusal));
            }
            _refusal = null;
            _token = token ?? PosingServerDefaults.Token;
            return ConnectionOwner.ConnectAsync();
        }

        /// <summary>Closes the connection and connects again (e.g. after <see cref="ServerAddress"/> changed).</summary>
        public Task<PosingConnection> ReconnectAsync(string? token = null)
        {
            Disconnect();
            return ConnectAsync(token);
        }

        // The owner calls this on the thread that called ConnectAsync (the main thread), so the
        // binding is built and the settings read there; only the handshake runs in the background.
        private Task<PosingConnection> OpenConnectionAsync(System.Threading.CancellationToken cancellationToken)
        {
            var binding = Binding;
            return PosingConnection.ConnectAsync(EffectiveServerAddress, _token, PosingHttpHandlers.Create(), binding.Rig,
                BuildJointMap(), cancellationToken);
        }

        /// <summary>Closes the connection (if any) and cancels an attempt under way; the next <see cref="ConnectAsync"/> connects again.</summary>
        public void Disconnect()
        {
            _owner?.Disconnect();
        }

        /// <summary>The enabled pins as the core takes them (character space; target Transforms resolved).</summary>
        public List<PosingPin> BuildPins()
        {
            var binding = Binding;
            var list = new List<PosingPin>(pins.Count);
            foreach (var data in pins)
            {
                if (!data.enabled || binding.IndexOf(data.bone) < 0)
                    continue;
                var pin = new PosingPin(data.bone.ToString(), data.kind)
                {
                    Looseness = Mathf.Clamp01(data.looseness),
                    Weight = Mathf.Clamp01(data.weight),
                    LocalDirection = data.localDirection.AsNumerics(),
                };
                var target = data.target;
                switch (data.kind)
                {
                    case PinKind.Position:
                        pin.Target = (target != null ? binding.SceneToCharacter(target.position) : data.position).AsNumerics();
                        break;
                    case PinKind.Rotation:
                        pin.Rotation = (target != null ? binding.SceneToCharacter(target.rotation) : data.rotation).AsNumerics();
                        break;
                    case PinKind.LookAt:
                        pin.Target = (target != null ? binding.SceneToCharacter(target.position) : data.lookAtPosition).AsNumerics();
                        break;
                }
                list.Add(pin);
            }
            return list;
        }

        /// <summary>Finds the pin of a bone and kind, or null.</summary>
        public PosingPinData? FindPin(HumanBodyBones bone, PinKind kind)
        {
            foreach (var pin in pins)
                if (pin.bone == bone && pin.kind == kind)
                    return pin;
            return null;
        }

        /// <summary>Adds a pin holding the bone where it is now (record the rig for Undo first); returns the existing one if present.</summary>
        public PosingPinData AddPinAtCurrentPose(HumanBodyBones bone, PinKind kind)
        {
            var existing = FindPin(bone, kind);
            if (existing != null)
                return existing;
            var binding = Binding;
            // `== null`, never `??`/`?.`, on a UnityEngine.Object: a destroyed one is only "fake
            // null" (Unity's == says null, C#'s null checks do not), and would throw later instead.
            var transform = binding.TransformOf(bone);
            if (transform == null)
                throw new ArgumentException($"the avatar has no {bone} bone (or it was destroyed)", nameof(bone));
            var pin = new PosingPinData
            {
                bone = bone,
                kind = kind,
                position = binding.SceneToCharacter(transform.position),
                rotation = binding.SceneToCharacter(transform.rotation),
                lookAtPosition = binding.SceneToCharacter(transform.position + transform.rotation * new Vector3(0f, 0f, 0.5f)),
            };
            pins.Add(pin);
            return pin;
        }

        /// <summary>The default pins: both feet held in place (position and rotation). Record the rig for Undo first.</summary>
        public void PinFeet()
        {
            foreach (var foot in new[] { HumanBodyBones.LeftFoot, HumanBodyBones.RightFoot })
            {
                if (Binding.IndexOf(foot) < 0)
                    continue;
                AddPinAtCurrentPose(foot, PinKind.Position);
                AddPinAtCurrentPose(foot, PinKind.Rotation);
            }
        }

        /// <summary>Main thread: takes the newest answer not yet applied (see <see cref="ApplyPose"/>).</summary>
        public bool TryTakePendingPose(out RetargetedPose pose)
        {
            var connection = Connection;
            if (connection != null && connection.TryTakePose(out pose))
                return true;
            pose = null!;
            return false;
        }

        /// <summary>Main thread: writes a pose to the bones a server joint drives (the editor records <see cref="DrivenTransforms"/> for Undo first).</summary>
        public void ApplyPose(RetargetedPose pose)
        {
            Binding.Apply(pose, DrivenBones());
            _lastPose = pose;
        }

        /// <summary>The newest pose applied, or null (its <see cref="RetargetedPose.UnmetPins"/> are the pins out of reach).</summary>
        public RetargetedPose? LastAppliedPose => _lastPose;

        /// <summary>
        /// The Transforms a pose writes (<see cref="Retargeter.DrivenBones"/>: the bones a server
        /// joint drives, and the hips), the only ones to record for Undo; every bone while not connected.
        /// </summary>
        public IReadOnlyList<Transform> DrivenTransforms()
        {
            var transforms = Binding.Transforms;
            var retargeter = Connection?.Retargeter;
            if (retargeter == null || retargeter.Rig.BoneCount != transforms.Count)
                return transforms;
            if (retargeter != _drivenTransformsFor || _drivenTransforms == null)
            {
                var list = new List<Transform>(retargeter.DrivenBoneIndices.Count);
                foreach (var b in retargeter.DrivenBoneIndices)
                    list.Add(transforms[b]);
                _drivenTransforms = list;
                _drivenTransformsFor = retargeter;
            }
            return _drivenTransforms;
        }

        // Which rig bones the current retargeter drives (null: unknown, write all).
        private IReadOnlyList<bool>? DrivenBones() => Connection?.Retargeter.DrivenBones;

        private void Start()
        {
            if (Application.IsPlaying(this) && followTargetsInPlayMode)
                ConnectAsync().ContinueWith(t =>
                {
                    // ConnectionError already says why; observe the fault so it is not reported twice.
                    _ = t.Exception;
                }, TaskContinuationOptions.OnlyOnFaulted);
        }

        private void LateUpdate()
        {
            // Edit mode is driven by the editor tool (EditorApplication.update), with Undo.
            if (!Application.IsPlaying(this))
                return;
            var connection = Connection;
            if (connection == null)
                return;
            // Once per connection (pins without targets), then whenever a target moves.
            var moved = TargetsMoved();
            if (followTargetsInPlayMode && (moved || _playModeSentOn != connection))
            {
                _playModeSentOn = connection;
                connection.Send(BuildPins(), RefineIterations);
            }
            if (connection.TryTakePose(out var pose))
                _lastPose = pose;
            // Every frame: the Animator has just overwritten the bones.
            if (_lastPose != null)
                Binding.Apply(_lastPose, DrivenBones());
        }

        private bool TargetsMoved()
        {
            var moved = false;
            var k = 0;
            foreach (var pin in pins)
            {
                if (!pin.enabled || pin.target == null)
                    continue;
                var position = pin.target.position;
                var rotation = pin.target.rotation;
                if (k >= _lastTargetPositions.Count)
                {
                    _lastTargetPositions.Add(position);
                    _lastTargetRotations.Add(rotation);
                    moved = true;
                }
                else if (_lastTargetPositions[k] != position || _lastTargetRotations[k] != rotation)
                {
                    _lastTargetPositions[k] = position;
                    _lastTargetRotations[k] = rotation;
                    moved = true;
                }
                k++;
            }
            return moved;
        }

        // [ExecuteAlways]: also in edit mode (disabled, deleted, scene closed, before a domain reload).
        private void OnDisable()
        {
            Disconnect();
        }

        private void OnDestroy()
        {
            _owner?.Dispose();
            _owner = null;
        }
    }
}
