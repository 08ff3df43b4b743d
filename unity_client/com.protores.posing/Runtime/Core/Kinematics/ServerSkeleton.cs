#nullable enable
using System;
using System.Collections.Generic;
using System.Numerics;

namespace ProtoRes.Posing.Kinematics
{
    /// <summary>
    /// The skeleton the server's model was trained on (from <c>GetSkeleton</c>), in the server's
    /// frame: right-handed, Y up, metres. Joint 0 is the root; parents precede children.
    /// </summary>
    public sealed class ServerSkeleton
    {
        private readonly Dictionary<string, int> _indexByName;

        /// <summary>Joint names, in index order.</summary>
        public IReadOnlyList<string> JointNames { get; }

        /// <summary>Parent index per joint, -1 for the root.</summary>
        public IReadOnlyList<int> Parents { get; }

        /// <summary>Each joint's origin in its parent's frame (metres); the root's is its rest position.</summary>
        public IReadOnlyList<Vector3> RestOffsets { get; }

        /// <summary>Left/right mirror pairs of joint indices.</summary>
        public IReadOnlyList<(int Left, int Right)> MirrorPairs { get; }

        /// <summary>Number of joints.</summary>
        public int JointCount => JointNames.Count;

        /// <summary>Builds a skeleton, checking that names are unique and parents precede children.</summary>
        public ServerSkeleton(IReadOnlyList<string> jointNames, IReadOnlyList<int> parents,
            IReadOnlyList<Vector3> restOffsets, IReadOnlyList<(int Left, int Right)>? mirrorPairs = null)
        {
            if (jointNames.Count == 0)
                throw new ArgumentException("a skeleton needs at least one joint", nameof(jointNames));
            if (parents.Count != jointNames.Count || restOffsets.Count != jointNames.Count)
                throw new ArgumentException(
                    $"{jointNames.Count} joint names but {parents.Count} parents and {restOffsets.Count} rest offsets");
            _indexByName = new Dictionary<string, int>(StringComparer.Ordinal);
            for (var j = 0; j < jointNames.Count; j++)
            {
                if (_indexByName.ContainsKey(jointNames[j]))
                    throw new ArgumentException($"joint name '{jointNames[j]}' appears twice", nameof(jointNames));
                _indexByName.Add(jointNames[j], j);
                var parent = parents[j];
                if (j == 0 ? parent != -1 : parent < 0 || parent >= j)
                    throw new ArgumentException(
                        $"joint {j} ('{jointNames[j]}') has parent {parent}: the root is joint 0 and parents precede children",
                        nameof(parents));
            }
            JointNames = jointNames;
            Parents = parents;
            RestOffsets = restOffsets;
            MirrorPairs = mirrorPairs ?? Array.Empty<(int, int)>();
        }

        /// <summary>The index of a joint by name, or -1.</summary>
        public int IndexOf(string jointName) => _indexByName.TryGetValue(jointName, out var index) ? index : -1;

        /// <summary>Reads the wire message (<c>protores.v1.Skeleton</c>).</summary>
        internal static ServerSkeleton FromMessage(Protores.V1.Skeleton message)
        {
            var count = message.JointNames.Count;
            if (message.RestOffsets.Count != 3 * count)
                throw new FormatException($"skeleton has {count} joints but {message.RestOffsets.Count} rest offset values (want {3 * count})");
            if (message.MirrorPairs.Count % 2 != 0)
                throw new FormatException("skeleton mirror_pairs has an odd number of entries");
            var names = new string[count];
            var parents = new int[count];
            var offsets = new Vector3[count];
            for (var j = 0; j < count; j++)
            {
                names[j] = message.JointNames[j];
                parents[j] = message.Parents[j];
                offsets[j] = new Vector3((float)message.RestOffsets[3 * j], (float)message.RestOffsets[3 * j + 1],
                    (float)message.RestOffsets[3 * j + 2]);
            }
            var pairs = new (int, int)[message.MirrorPairs.Count / 2];
            for (var p = 0; p < pairs.Length; p++)
                pairs[p] = (message.MirrorPairs[2 * p], message.MirrorPairs[2 * p + 1]);
            return new ServerSkeleton(names, parents, offsets, pairs);
        }
    }
}
