#nullable enable
namespace ProtoRes.Posing.Retargeting
{
    /// <summary>What a <see cref="PosingPin"/> holds its bone to.</summary>
    public enum PinKind
    {
        /// <summary>The bone's world position goes to <see cref="PosingPin.Target"/>.</summary>
        Position = 0,

        /// <summary>The bone's world rotation goes to <see cref="PosingPin.Rotation"/>.</summary>
        Rotation = 1,

        /// <summary>The bone's <see cref="PosingPin.LocalDirection"/> points at <see cref="PosingPin.Target"/>.</summary>
        LookAt = 2,
    }
}
