#nullable enable
namespace ProtoRes.Posing.Editor
{
    /// <summary>What <see cref="PosingPanelGUI.DrawPin"/> did to a pin.</summary>
    public enum PinEdit
    {
        /// <summary>Nothing.</summary>
        None,

        /// <summary>A value changed (recorded for Undo).</summary>
        Changed,

        /// <summary>The pin was removed (recorded for Undo).</summary>
        Removed,
    }
}
