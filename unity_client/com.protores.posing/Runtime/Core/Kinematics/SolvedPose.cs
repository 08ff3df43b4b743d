#nullable enable
using System;
using System.Collections.Generic;
using System.Numerics;

namespace ProtoRes.Posing.Kinematics
{
    /// <summary>
    /// One answer of the pose service, decoded, in the server's frame (right-handed, Y up,
    /// metres; quaternions (x, y, z, w) as <see cref="Quaternion"/>).
    /// </summary>
    public sealed class SolvedPose
    {
        /// <summary>The request's sequence number this answers.</summary>
        public ulong Sequence { get; }

        /// <summary>Stream requests replaced by newer ones since the previous answer (0 on unary).</summary>
        public uint Skipped { get; }

        /// <summary>The root's world position (metres).</summary>
        public Vector3 RootPosition { get; }

        /// <summary>Each joint's rotation in its parent's frame (the root's is its world rotation).</summary>
        public IReadOnlyList<Quaternion> LocalRotations { get; }

        /// <summary>World joint positions, when the request asked for <c>return_global</c>; else null.</summary>
        public IReadOnlyList<Vector3>? GlobalPositions { get; }

        /// <summary>World joint rotations, when the request asked for <c>return_global</c>; else null.</summary>
        public IReadOnlyList<Quaternion>? GlobalRotations { get; }

        /// <summary>The model that solved it.</summary>
        public string ModelId { get; }

        /// <summary>Server-side solve time (forward pass and refinement), seconds.</summary>
        public float SolveSeconds { get; }

        /// <summary>How many requests shared that forward pass.</summary>
        public uint BatchSize { get; }

        /// <summary>Refinement iterations this pose ran on the server: 0 when off, else up to the
        /// count asked for, fewer once its effectors were met.</summary>
        public int RefineIterations { get; }

        /// <summary>
        /// Indices (into the request's effectors) of strict effectors the server could not meet
        /// together with the others: targets out of reach. Empty without refinement.
        /// </summary>
        public IReadOnlyList<int> UnmetEffectors { get; }

        /// <summary>Builds a pose from its parts (tests and retargeting use this).</summary>
        public SolvedPose(ulong sequence, uint skipped, Vector3 rootPosition, IReadOnlyList<Quaternion> localRotations,
            IReadOnlyList<Vector3>? globalPositions = null, IReadOnlyList<Quaternion>? globalRotations = null,
            string modelId = "", float solveSeconds = 0f, uint batchSize = 1, int refineIterations = 0,
            IReadOnlyList<int>? unmetEffectors = null)
        {
            Sequence = sequence;
            Skipped = skipped;
            RootPosition = rootPosition;
            LocalRotations = localRotations;
            GlobalPositions = globalPositions;
            GlobalRotations = globalRotations;
            ModelId = modelId;
            SolveSeconds = solveSeconds;
            BatchSize = batchSize;
            RefineIterations = refineIterations;
            UnmetEffectors = unmetEffectors ?? Array.Empty<int>();
        }

        /// <summary>Decodes the wire message; throws <see cref="FormatException"/> on malformed arrays.</summary>
        internal static SolvedPose FromMessage(Protores.V1.SolveResponse message)
        {
            if (message.RootPosition.Count != 3)
                throw new FormatException($"root_position has {message.RootPosition.Count} values, want 3");
            if (message.LocalRotations.Count % 4 != 0 || message.LocalRotations.Count == 0)
                throw new FormatException($"local_rotations has {message.LocalRotations.Count} values, want 4 per joint");
            var joints = message.LocalRotations.Count / 4;
            var local = new Quaternion[joints];
            for (var j = 0; j < joints; j++)
                local[j] = new Quaternion(message.LocalRotations[4 * j], message.LocalRotations[4 * j + 1],
                    message.LocalRotations[4 * j + 2], message.LocalRotations[4 * j + 3]);
            Vector3[]? globalPositions = null;
            if (message.GlobalPositions.Count > 0)
            {
                if (message.GlobalPositions.Count != 3 * joints)
                    throw new FormatException($"global_positions has {message.GlobalPositions.Count} values, want {3 * joints}");
                globalPositions = new Vector3[joints];
                for (var j = 0; j < joints; j++)
                    globalPositions[j] = new Vector3(message.GlobalPositions[3 * j], message.GlobalPositions[3 * j + 1],
                        message.GlobalPositions[3 * j + 2]);
            }
            Quaternion[]? globalRotations = null;
            if (message.GlobalRotations.Count > 0)
            {
                if (message.GlobalRotations.Count != 4 * joints)
                    throw new FormatException($"global_rotations has {message.GlobalRotations.Count} values, want {4 * joints}");
                globalRotations = new Quaternion[joints];
                for (var j = 0; j < joints; j++)
                    globalRotations[j] = new Quaternion(message.GlobalRotations[4 * j], message.GlobalRotations[4 * j + 1],
                        message.GlobalRotations[4 * j + 2], message.GlobalRotations[4 * j + 3]);
            }
            var unmet = new int[message.UnmetEffectors.Count];
            for (var i = 0; i < unmet.Length; i++)
            {
                if (message.UnmetEffectors[i] > int.MaxValue)
                    throw new FormatException($"unmet_effectors[{i}] = {message.UnmetEffectors[i]} is no effector index");
                unmet[i] = (int)message.UnmetEffectors[i];
            }
            var root = new Vector3(message.RootPosition[0], message.RootPosition[1], message.RootPosition[2]);
            return new SolvedPose(message.Sequence, message.Skipped, root, local, globalPositions, globalRotations,
                message.ModelId, message.SolveSeconds, message.BatchSize, message.RefineIterations, unmet);
        }

        /// <summary>This pose as a request's <c>current_pose</c> (root position and local rotations).</summary>
        internal Protores.V1.CurrentPose ToCurrentPose()
        {
            var message = new Protores.V1.CurrentPose();
            message.RootPosition.Add(RootPosition.X);
            message.RootPosition.Add(RootPosition.Y);
            message.RootPosition.Add(RootPosition.Z);
            foreach (var q in LocalRotations)
            {
                message.LocalRotations.Add(q.X);
                message.LocalRotations.Add(q.Y);
                message.LocalRotations.Add(q.Z);
                message.LocalRotations.Add(q.W);
            }
            return message;
        }
    }
}
