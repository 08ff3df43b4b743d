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
    /// <see cref="HumanoidRigBinding"/> from the avatar's rest pose, and owns the
    /// <see cref="PosingConnection"/>. In the editor the ProtoRes Posing tool drives it (and writes
    /// bones through Undo); in play mode it streams whenever pin targets move and re-applies the
    /// newest pose in LateUpdate, after the Animator.
    /// </summary>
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
        private PosingConnection? _connection;
        private Task<PosingConnection>? _connecting;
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

        /// <summary>The open connection, or null.</summary>
        public PosingConnection? Connection
        {
            get
            {
                // Closed behind our back (domain reload, play-mode change): forget it, reconnect on demand.
                if (_connection != null && _connection.IsDisposed)
                    _connection = null;
                return _connection;
            }
        }

        /// <summary>Whether a connection attempt is under way.</summary>
        public bool IsConnecting => _connecting != null && !_connecting.IsCompleted;

        /// <summary>Why the last connection attempt failed, or null.</summary>
        public string? ConnectionError { get; private set; }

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
        /// Connects (once; a second call returns the same attempt). Continues on the caller's
        /// context, so in the editor and in play mode it resumes on the main thread.
        /// </summary>
        public Task<PosingConnection> ConnectAsync(string? token = null)
        {
            var open = Connection;
            if (open != null)
                return Task.FromResult(open);
            if (_connecting != null && !_connecting.IsCompleted)
                return _connecting;
            _connecting = ConnectCoreAsync(token ?? PosingServerDefaults.Token);
            return _connecting;
        }

        private async Task<PosingConnection> ConnectCoreAsync(string? token)
        {
            ConnectionError = null;
            try
            {
                var binding = Binding;
                var address = EffectiveServerAddress;
                var connection = await PosingConnection.ConnectAsync(address, token, PosingHttpHandlers.Create(), binding.Rig, BuildJointMap());
                if (this == null || !isActiveAndEnabled)
                {
                    // Disabled or destroyed while connecting: do not leave a channel behind.
                    connection.Dispose();
                    throw new InvalidOperationException("the rig was disabled while connecting");
                }
                _connection = connection;
                return connection;
            }
            catch (Exception error)
            {
                ConnectionError = error.Message;
                throw;
            }
        }

        /// <summary>Closes the connection (if any).</summary>
        public void Disconnect()
        {
            var connection = _connection;
            _connection = null;
            _connecting = null;
            connection?.Dispose();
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
            var transform = binding.TransformOf(bone)
                            ?? throw new ArgumentException($"the avatar has no {bone} bone", nameof(bone));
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
            if (Application.isPlaying && followTargetsInPlayMode)
                ConnectAsync().ContinueWith(t =>
                {
                    // ConnectionError already says why; observe the fault so it is not reported twice.
                    _ = t.Exception;
                }, TaskContinuationOptions.OnlyOnFaulted);
        }

        private void LateUpdate()
        {
            // Edit mode is driven by the editor tool (EditorApplication.update), with Undo.
            if (!Application.isPlaying)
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

        private void OnDisable()
        {
            Disconnect();
        }
    }
}
