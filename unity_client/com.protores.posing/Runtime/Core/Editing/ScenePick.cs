#nullable enable
namespace ProtoRes.Posing.Editing
{
    /// <summary>
    /// Who gets the mouse in the scene view, as distances for IMGUI's nearest-control pick
    /// (Unity's <c>HandleUtility.AddControl</c>: the smallest distance wins, a tie goes to the
    /// control registered later, and anything farther than a few pixels is no pick).
    /// </summary>
    public static class ScenePick
    {
        /// <summary>A distance no control is picked at.</summary>
        public const float NeverPicked = float.PositiveInfinity;

        /// <summary>
        /// Whether the point (GUI coordinates) lies on the panel's rectangle (edges included):
        /// there the panel claims the mouse, so a click on it neither selects what is behind it
        /// nor reaches a dot or handle under it.
        /// </summary>
        public static bool OverPanel(float pointX, float pointY, float panelX, float panelY, float panelWidth, float panelHeight) =>
            panelWidth > 0f && panelHeight > 0f
            && pointX >= panelX && pointX <= panelX + panelWidth
            && pointY >= panelY && pointY <= panelY + panelHeight;

        /// <summary>
        /// The distance the panel registers (last, so it wins ties): 0 over it, else never picked.
        /// </summary>
        public static float PanelDistance(bool overPanel) => overPanel ? 0f : NeverPicked;

        /// <summary>
        /// The distance a joint's dot registers: never picked over the panel, nor when it is the
        /// selected joint and shows handles (the handle's centre sits on the dot, and a click there
        /// means "grab the handle", not "unpin"); otherwise <paramref name="distanceToDot"/>.
        /// </summary>
        public static float DotDistance(float distanceToDot, bool overPanel, bool isSelectedWithHandles) =>
            overPanel || isSelectedWithHandles ? NeverPicked : distanceToDot;
    }
}
