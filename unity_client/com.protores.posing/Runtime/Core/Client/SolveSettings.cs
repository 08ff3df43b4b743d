#nullable enable
using System;

namespace ProtoRes.Posing.Client
{
    /// <summary>
    /// How the server solves a request (the wire's <c>SolveOptions</c>). Immutable: make one
    /// with the constructor's named arguments and change it with the <c>With…</c> methods,
    /// which return a copy. <see cref="Default"/> is what a call without settings uses.
    /// </summary>
    public sealed class SolveSettings : IEquatable<SolveSettings>
    {
        /// <summary>The most refinement iterations a request may ask for (the server's limit).</summary>
        public const int MaxRefineIterations = 1000;

        /// <summary>World positions and rotations on, the server's default refinement, feet grounded.</summary>
        public static SolveSettings Default { get; } = new SolveSettings();

        /// <summary>Settings of a solve; the defaults are <see cref="Default"/>'s.</summary>
        /// <param name="returnGlobal">Whether the answer also carries every joint's world position and rotation.</param>
        /// <param name="refineIterations">
        /// Refinement (exact effectors) budget per try: 0 = the server's default
        /// (<c>ServerInfo.default_refine_iterations</c>), -1 = off, N in 1..<see cref="MaxRefineIterations"/>
        /// = up to N iterations (30 is the recommended budget for exact effectors).
        /// </param>
        /// <param name="freeFeet">
        /// false: when no effector is on a leg, soft effectors keep the feet on the floor
        /// (y = 0); true: the feet go where the network puts them.
        /// </param>
        public SolveSettings(bool returnGlobal = true, int refineIterations = 0, bool freeFeet = false)
        {
            if (refineIterations < -1 || refineIterations > MaxRefineIterations)
                throw new ArgumentOutOfRangeException(nameof(refineIterations), refineIterations,
                    $"use -1 (off), 0 (the server's default) or 1..{MaxRefineIterations}");
            ReturnGlobal = returnGlobal;
            RefineIterations = refineIterations;
            FreeFeet = freeFeet;
        }

        /// <summary>Whether the answer also carries every joint's world position and rotation.</summary>
        public bool ReturnGlobal { get; }

        /// <summary>Refinement budget per try: 0 = the server's default, -1 = off, N &gt; 0 = up to N iterations.</summary>
        public int RefineIterations { get; }

        /// <summary>Whether the feet are left where the network puts them instead of grounded.</summary>
        public bool FreeFeet { get; }

        /// <summary>A copy with another <see cref="ReturnGlobal"/>.</summary>
        public SolveSettings WithReturnGlobal(bool returnGlobal) => new SolveSettings(returnGlobal, RefineIterations, FreeFeet);

        /// <summary>A copy with another <see cref="RefineIterations"/> (-1, 0 or 1..<see cref="MaxRefineIterations"/>).</summary>
        public SolveSettings WithRefineIterations(int refineIterations) => new SolveSettings(ReturnGlobal, refineIterations, FreeFeet);

        /// <summary>A copy with another <see cref="FreeFeet"/>.</summary>
        public SolveSettings WithFreeFeet(bool freeFeet) => new SolveSettings(ReturnGlobal, RefineIterations, freeFeet);

        /// <inheritdoc/>
        public bool Equals(SolveSettings? other) =>
            other != null && other.ReturnGlobal == ReturnGlobal && other.RefineIterations == RefineIterations && other.FreeFeet == FreeFeet;

        /// <inheritdoc/>
        public override bool Equals(object? obj) => Equals(obj as SolveSettings);

        /// <inheritdoc/>
        public override int GetHashCode() => (RefineIterations * 4) ^ (ReturnGlobal ? 1 : 0) ^ (FreeFeet ? 2 : 0);

        /// <summary>E.g. <c>return_global=True refine_iterations=30 free_feet=False</c>.</summary>
        public override string ToString() =>
            $"return_global={ReturnGlobal} refine_iterations={RefineIterations} free_feet={FreeFeet}";

        /// <summary>The wire message: the one place settings become a <c>protores.v1.SolveOptions</c> (a fresh one each call).</summary>
        internal Protores.V1.SolveOptions ToMessage() =>
            new Protores.V1.SolveOptions { ReturnGlobal = ReturnGlobal, RefineIterations = RefineIterations, FreeFeet = FreeFeet };
    }
}
