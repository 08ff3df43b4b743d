#nullable enable
using System;
using System.Collections.Generic;
using System.Numerics;
using ProtoRes.Posing.Client;
using ProtoRes.Posing.Kinematics;
using Quaternion = System.Numerics.Quaternion;

namespace ProtoRes.Posing.Retargeting
{
    /// <summary>
    /// Carries server poses onto a humanoid rig and the user's pins back to the server.
    /// <para>
    /// Notation: <c>C</c> = <see cref="CoordinateFrames"/>' X mirror; <c>G_j</c> = server world
    /// rotation of joint j (server rest frames are world-aligned, so it is also the delta from
    /// rest); <c>R0_b</c> = the bone's rest rotation in the character's space; <c>A_b</c> = the
    /// bone's rest alignment (below). A bone following joint j gets
    /// <c>W_b = C(G_j) · A_b · R0_b</c>; a bone following no joint keeps its rest local
    /// rotation (<c>W_b = W_parent · L0_b</c>); then <c>L_b = W_parent⁻¹ · W_b</c> in hierarchy order.
    /// </para>
    /// <para>
    /// <b>Rest alignment</b> (A-pose rigs): <c>A_b</c> is the shortest-arc rotation taking the
    /// bone's rest direction (towards the bone of its first mapped child joint) onto the server's
    /// rest direction for the joint, both in Unity's frame. With it, every mapped bone points
    /// exactly where the server's bone points; it is the identity for a rig whose rest pose
    /// matches the server's T-pose. A bone with several mapped children aligns to the first in
    /// the server's joint order (Hips to abdomen, Chest to neck in the default map); the others
    /// (thighs, upper arms) keep their rest offsets relative to it, and their own bones align
    /// themselves. Bones without a mapped child joint (head, hands, feet in the default map)
    /// have <c>A_b = 1</c>: their rest orientation is taken to be the server's.
    /// </para>
    /// <para>
    /// <b>Scale and position</b>: <c>s = h_server / h_rig</c>, each the rest height of the hips
    /// above the mean of the two ankles (the rig's "LeftFoot" and "RightFoot" bones and the
    /// server joints they follow). Points map by <c>p_s = s · C(p)</c> and back by
    /// <c>p = C(p_s) / s</c>: the character's origin and ground plane map onto the server's,
    /// whose poses stand on y = 0. This is the design note's
    /// <c>p_s = C(p − hips_rest) · s + rest_root_s</c> with the server's rest root placed at
    /// <c>rest_root_s = s · C(hips_rest)</c> (the shipped skeleton's own rest root is its
    /// origin, below the ground its poses stand on), and the hips go to
    /// <c>C(root_s − rest_root_s) / s + hips_rest = C(root_s) / s</c>.
    /// </para>
    /// <para>
    /// Effectors: rotation <c>q_s = C(Q · (A_b R0_b)⁻¹)</c>; look-at direction
    /// <c>d_s = normalize(C(A_b · R0_b · d_local))</c>. Position and look-at tolerances are
    /// lengths (training adds the look-at noise to the target point) and scale × s; rotation
    /// tolerances are angles and stay as they are.
    /// </para>
    /// Lookups are resolved to indices on construction; <see cref="Apply(SolvedPose, RetargetedPose)"/>
    /// allocates nothing. Edits to the <see cref="JointMap"/> after construction are not seen:
    /// build a new retargeter. Safe to call from several threads (Apply serialises on a lock),
    /// as long as no two calls share one <see cref="RetargetedPose"/>.
    /// </summary>
    public sealed class Retargeter
    {
        private readonly int[] _jointOfBone;      // bone entries: joint index or -1
        private readonly int[] _pointJointOfBone; // point entries: joint index or -1
        private readonly int[] _boneOfJoint;      // bone entries: bone index or -1
        private readonly Quaternion[] _alignment;         // A_b
        private readonly Quaternion[] _alignedRest;       // A_b · R0_b
        private readonly Quaternion[] _alignedRestInverse;
        private readonly Vector3[] _serverRestPositions;
        private readonly Vector3[] _serverPositions;      // Apply's scratch
        private readonly Quaternion[] _serverRotations;   // Apply's scratch
        private readonly object _scratchLock = new object();
        private readonly bool[] _driven;
        private readonly int[] _drivenIndices;

        /// <summary>The server's skeleton.</summary>
        public ServerSkeleton Skeleton { get; }

        /// <summary>The character's rig.</summary>
        public HumanoidRig Rig { get; }

        /// <summary>The bone that follows the server's root joint and carries the position.</summary>
        public int HipsBoneIndex { get; }

        /// <summary><c>s = h_server / h_rig</c>: server metres per character metre.</summary>
        public float Scale { get; }

        /// <summary>The server's rest root height above its feet (metres).</summary>
        public float ServerHipHeight { get; }

        /// <summary>The rig's rest hips height above its feet (character metres).</summary>
        public float RigHipHeight { get; }

        /// <summary>
        /// Resolves the map against the skeleton and rig (see <see cref="JointMap.Validate"/> for
        /// the errors), measures both hip heights and computes every bone's rest alignment.
        /// </summary>
        public Retargeter(ServerSkeleton skeleton, HumanoidRig rig, JointMap map)
        {
            map.Validate(skeleton, rig);
            Skeleton = skeleton;
            Rig = rig;
            var boneCount = rig.BoneCount;
            var jointCount = skeleton.JointCount;
            _jointOfBone = Filled(boneCount, -1);
            _pointJointOfBone = Filled(boneCount, -1);
            _boneOfJoint = Filled(jointCount, -1);
            foreach (var pair in map.Bones)
            {
                var joint = skeleton.IndexOf(pair.Key);
                var bone = rig.IndexOf(pair.Value);
                _jointOfBone[bone] = joint;
                _boneOfJoint[joint] = bone;
            }
            foreach (var pair in map.Points)
            {
                var bone = rig.IndexOf(pair.Value);
                if (bone >= 0) // points on bones the rig lacks are ignored
                    _pointJointOfBone[bone] = skeleton.IndexOf(pair.Key);
            }
            HipsBoneIndex = _boneOfJoint[0];
            _driven = new bool[boneCount];
            var drivenIndices = new List<int>();
            for (var b = 0; b < boneCount; b++)
            {
                _driven[b] = _jointOfBone[b] >= 0 || b == HipsBoneIndex;
                if (_driven[b])
                    drivenIndices.Add(b);
            }
            _drivenIndices = drivenIndices.ToArray();

            _serverRestPositions = new Vector3[jointCount];
            ForwardKinematics.RestPositions(skeleton, _serverRestPositions);
            _serverPositions = new Vector3[jointCount];
            _serverRotations = new Quaternion[jointCount];

            RigHipHeight = MeasureRigHipHeight();
            ServerHipHeight = MeasureServerHipHeight();
            if (!(RigHipHeight > 0f) || !(ServerHipHeight > 0f))
                throw new ArgumentException(
                    $"hip heights above the feet must be positive: rig {RigHipHeight} m, server {ServerHipHeight} m " +
                    "(is the rig Y up, in its rest pose?)");
            Scale = ServerHipHeight / RigHipHeight;

            _alignment = new Quaternion[boneCount];
            _alignedRest = new Quaternion[boneCount];
            _alignedRestInverse = new Quaternion[boneCount];
            for (var b = 0; b < boneCount; b++)
            {
                _alignment[b] = _jointOfBone[b] >= 0 ? RestAlignmentFor(b) : Quaternion.Identity;
                _alignedRest[b] = Quaternion.Normalize(_alignment[b] * rig.RestWorldRotations[b]);
                _alignedRestInverse[b] = Quaternion.Inverse(_alignedRest[b]);
            }
        }

        /// <summary>
        /// Per rig bone, whether a pose writes it: the bones a server joint drives, and the hips
        /// (which carry the root's position). Bones outside it (fingers, eyes, toes, shoulders with
        /// the default map) keep what they hold, so only these need recording for Undo.
        /// </summary>
        public IReadOnlyList<bool> DrivenBones => _driven;

        /// <summary>The indices of <see cref="DrivenBones"/> that are true, ascending.</summary>
        public IReadOnlyList<int> DrivenBoneIndices => _drivenIndices;

        /// <summary>The server joint bone <paramref name="bone"/> follows, or -1.</summary>
        public int JointOfBone(int bone) => _jointOfBone[bone];

        /// <summary>The server joint a position pin on bone <paramref name="bone"/> targets (a bone or point entry), or -1.</summary>
        public int PinJointOfBone(int bone) => _jointOfBone[bone] >= 0 ? _jointOfBone[bone] : _pointJointOfBone[bone];

        /// <summary>The bone that follows server joint <paramref name="joint"/>, or -1.</summary>
        public int BoneOfJoint(int joint) => _boneOfJoint[joint];

        /// <summary>The bone's rest alignment <c>A_b</c> (identity for unmapped bones and bones without a mapped child).</summary>
        public Quaternion RestAlignment(int bone) => _alignment[bone];

        /// <summary>Retargets a pose into a new <see cref="RetargetedPose"/>.</summary>
        public RetargetedPose Apply(SolvedPose pose) => Apply(pose, new RetargetedPose(Rig.BoneCount));

        /// <summary>Retargets a pose into <paramref name="reuse"/> (overwritten and returned); allocates nothing.</summary>
        public RetargetedPose Apply(SolvedPose pose, RetargetedPose reuse)
        {
            if (reuse.BoneCount != Rig.BoneCount)
                throw new ArgumentException($"the pose to reuse has {reuse.BoneCount} bones; the rig has {Rig.BoneCount}", nameof(reuse));
            var bones = Rig.Bones;
            var local = reuse.LocalRotations;
            var world = reuse.WorldRotations;
            var positions = reuse.WorldPositions;
            lock (_scratchLock)
            {
                ForwardKinematics.Compute(Skeleton, pose.RootPosition, pose.LocalRotations, _serverPositions, _serverRotations);
                for (var b = 0; b < bones.Count; b++)
                {
                    var bone = bones[b];
                    var parent = bone.ParentIndex;
                    var joint = _jointOfBone[b];
                    var parentRotation = parent >= 0 ? world[parent] : Quaternion.Identity;
                    world[b] = joint >= 0
                        ? Quaternion.Normalize(CoordinateFrames.ToUnity(_serverRotations[joint]) * _alignedRest[b])
                        : Quaternion.Normalize(parentRotation * bone.RestLocalRotation);
                    local[b] = parent >= 0
                        ? Quaternion.Normalize(Quaternion.Inverse(parentRotation) * world[b])
                        : world[b];
                    if (b == HipsBoneIndex)
                    {
                        positions[b] = ToCharacterPoint(pose.RootPosition);
                        reuse.HipsLocalPosition = parent >= 0
                            ? Vector3.Transform(positions[b] - positions[parent], Quaternion.Inverse(parentRotation))
                            : positions[b];
                    }
                    else
                    {
                        positions[b] = parent >= 0
                            ? positions[parent] + Vector3.Transform(bone.RestLocalPosition, parentRotation)
                            : bone.RestLocalPosition;
                    }
                }
            }
            reuse.HipsBoneIndex = HipsBoneIndex;
            reuse.Sequence = pose.Sequence;
            reuse.Source = pose;
            reuse.UnmetEffectors = pose.UnmetEffectors;
            reuse.UnmetPins = Array.Empty<PosingPin>();
            reuse.RequestTag = 0;
            return reuse;
        }

        /// <summary>A point in the character's space → the server's frame: <c>s · C(p)</c>.</summary>
        public Vector3 ToServerPoint(Vector3 characterPoint) => CoordinateFrames.ToServer(characterPoint) * Scale;

        /// <summary>A point in the server's frame → the character's space: <c>C(p_s) / s</c>.</summary>
        public Vector3 ToCharacterPoint(Vector3 serverPoint) => CoordinateFrames.ToUnity(serverPoint) / Scale;

        /// <summary>A bone's rotation in the character's space → its joint's server world rotation: <c>C(Q · (A_b R0_b)⁻¹)</c>.</summary>
        public Quaternion ToServerRotation(int bone, Quaternion characterRotation) =>
            CoordinateFrames.ToServer(Quaternion.Normalize(characterRotation * _alignedRestInverse[bone]));

        /// <summary>A joint's server world rotation → the bone's rotation in the character's space: <c>C(G) · A_b · R0_b</c>.</summary>
        public Quaternion ToCharacterRotation(int bone, Quaternion serverRotation) =>
            Quaternion.Normalize(CoordinateFrames.ToUnity(serverRotation) * _alignedRest[bone]);

        /// <summary>A direction in the bone's local frame → the same direction in its joint's local frame: <c>normalize(C(A_b R0_b · d))</c>.</summary>
        public Vector3 ToServerLookDirection(int bone, Vector3 boneLocalDirection) =>
            Vector3.Normalize(CoordinateFrames.ToServer(Vector3.Transform(boneLocalDirection, _alignedRest[bone])));

        /// <summary>A direction in the joint's local frame → the bone's local frame: <c>normalize((A_b R0_b)⁻¹ · C(d_s))</c>.</summary>
        public Vector3 ToBoneLookDirection(int bone, Vector3 serverLocalDirection) =>
            Vector3.Normalize(Vector3.Transform(CoordinateFrames.ToUnity(serverLocalDirection), _alignedRestInverse[bone]));

        /// <summary>
        /// The server effector for a pin: the joint its bone follows (or, for position pins, the
        /// point it stands for), the target in the server's frame, the looseness slider through
        /// <see cref="ToleranceCurve"/> (position and look-at tolerances × s) and the weight. Throws
        /// <see cref="ArgumentException"/> for unknown or unmapped bones, rotation/look-at pins on
        /// points, non-finite values, a zero rotation or direction, or a weight outside [0, 1].
        /// </summary>
        public PoseEffector ToServer(PosingPin pin)
        {
            var bone = Rig.IndexOf(pin.Bone);
            if (bone < 0)
                throw new ArgumentException($"{pin}: the rig has no bone '{pin.Bone}'", nameof(pin));
            if (float.IsNaN(pin.Weight) || pin.Weight < 0f || pin.Weight > 1f)
                throw new ArgumentException($"{pin}: weight {pin.Weight} is outside [0, 1]", nameof(pin));
            float tolerance;
            try
            {
                tolerance = ToleranceCurve.ToleranceFromSlider(pin.Looseness);
            }
            catch (ArgumentException error)
            {
                throw new ArgumentException($"{pin}: {error.Message}", nameof(pin), error);
            }
            try
            {
                return EffectorFor(pin, bone, tolerance);
            }
            catch (ArgumentException error) when (error.ParamName != nameof(pin))
            {
                // A value the server would refuse (e.g. a target beyond PoseEffector.MaxMagnitude once scaled).
                throw new ArgumentException($"{pin}: {error.Message}", nameof(pin), error);
            }
        }

        private PoseEffector EffectorFor(PosingPin pin, int bone, float tolerance)
        {
            switch (pin.Kind)
            {
                case PinKind.Position:
                {
                    var joint = PinJointOfBone(bone);
                    if (joint < 0)
                        throw new ArgumentException($"{pin}: bone '{pin.Bone}' follows no server joint and is no point of one", nameof(pin));
                    RequireFinite(pin, pin.Target, "target");
                    return EffectorFactory.Position(Skeleton.JointNames[joint], ToServerPoint(pin.Target), tolerance * Scale, pin.Weight);
                }
                case PinKind.Rotation:
                {
                    var joint = MappedJointOrThrow(pin, bone);
                    var rotation = pin.Rotation;
                    var lengthSquared = rotation.LengthSquared();
                    if (!(lengthSquared > 0f) || float.IsInfinity(lengthSquared))
                        throw new ArgumentException($"{pin}: rotation {rotation} is zero or not finite", nameof(pin));
                    var server = ToServerRotation(bone, Quaternion.Normalize(rotation));
                    return EffectorFactory.Rotation(Skeleton.JointNames[joint], server, tolerance, pin.Weight);
                }
                case PinKind.LookAt:
                {
                    var joint = MappedJointOrThrow(pin, bone);
                    RequireFinite(pin, pin.Target, "target");
                    RequireFinite(pin, pin.LocalDirection, "local direction");
                    if (!(pin.LocalDirection.LengthSquared() > 0f))
                        throw new ArgumentException($"{pin}: local direction is zero", nameof(pin));
                    return EffectorFactory.LookAt(Skeleton.JointNames[joint], ToServerPoint(pin.Target),
                        ToServerLookDirection(bone, pin.LocalDirection), tolerance * Scale, pin.Weight); // tolerance: noise on the target point, a length
                }
                default:
                    throw new ArgumentException($"{pin}: unknown pin kind {(int)pin.Kind}", nameof(pin));
            }
        }

        private int MappedJointOrThrow(PosingPin pin, int bone)
        {
            var joint = _jointOfBone[bone];
            if (joint >= 0)
                return joint;
            throw new ArgumentException(
                _pointJointOfBone[bone] >= 0
                    ? $"{pin}: bone '{pin.Bone}' is a position-only point of joint '{Skeleton.JointNames[_pointJointOfBone[bone]]}'; only position pins can go on it"
                    : $"{pin}: bone '{pin.Bone}' follows no server joint",
                nameof(pin));
        }

        private static void RequireFinite(PosingPin pin, Vector3 value, string what)
        {
            if (!QuaternionMath.IsFinite(value))
                throw new ArgumentException($"{pin}: {what} {value} is not finite", nameof(pin));
        }


        private float MeasureRigHipHeight()
        {
            var (left, right) = FeetBones();
            return Rig.HeightAbove(HipsBoneIndex, left, right);
        }

        private float MeasureServerHipHeight()
        {
            var (left, right) = FeetBones();
            var leftY = _serverRestPositions[_jointOfBone[left]].Y;
            var rightY = _serverRestPositions[_jointOfBone[right]].Y;
            return _serverRestPositions[0].Y - 0.5f * (leftY + rightY);
        }

        private (int Left, int Right) FeetBones()
        {
            var left = Rig.IndexOf("LeftFoot");
            var right = Rig.IndexOf("RightFoot");
            if (left < 0 || right < 0 || _jointOfBone[left] < 0 || _jointOfBone[right] < 0)
                throw new ArgumentException(
                    "the rig's \"LeftFoot\" and \"RightFoot\" bones must both follow server joints: their rest height sets the scale");
            return (left, right);
        }

        /// <summary>
        /// <c>A_b</c> for a mapped bone: rotate its rest direction towards the bone of its first
        /// mapped child joint onto the server's rest direction between the two joints (mirrored).
        /// The child joint is the first, in index order, below the bone's joint with a bone entry,
        /// no bone entry between them, and its bone below this bone in the rig.
        /// </summary>
        private Quaternion RestAlignmentFor(int bone)
        {
            var joint = _jointOfBone[bone];
            for (var child = joint + 1; child < Skeleton.JointCount; child++)
            {
                var childBone = _boneOfJoint[child];
                if (childBone < 0 || NearestMappedAncestorJoint(child) != joint || !Rig.IsSelfOrAncestor(bone, childBone) || childBone == bone)
                    continue;
                var rigDirection = Rig.RestVectorBetween(bone, childBone);
                var serverDirection = CoordinateFrames.ToUnity(ServerRestVectorBetween(joint, child));
                if (rigDirection.LengthSquared() < 1e-12f || serverDirection.LengthSquared() < 1e-12f)
                    return Quaternion.Identity; // zero-length bone: no direction to align
                return QuaternionMath.FromTo(rigDirection, serverDirection);
            }
            return Quaternion.Identity;
        }

        // The sum of rest offsets from joint `ancestor` down to joint `descendant` (server rest frames are world-aligned).
        private Vector3 ServerRestVectorBetween(int ancestor, int descendant)
        {
            var sum = Vector3.Zero;
            for (var j = descendant; j != ancestor; j = Skeleton.Parents[j])
                sum += Skeleton.RestOffsets[j];
            return sum;
        }

        private int NearestMappedAncestorJoint(int joint)
        {
            for (var j = Skeleton.Parents[joint]; j >= 0; j = Skeleton.Parents[j])
                if (_boneOfJoint[j] >= 0)
                    return j;
            return -1;
        }

        private static int[] Filled(int count, int value)
        {
            var array = new int[count];
            for (var i = 0; i < count; i++)
                array[i] = value;
            return array;
        }
    }
}
