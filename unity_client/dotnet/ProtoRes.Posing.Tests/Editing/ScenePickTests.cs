// Who gets the mouse in the scene view (Runtime/Core/Editing/ScenePick.cs).
using ProtoRes.Posing.Editing;
using Xunit;

namespace ProtoRes.Posing.Tests.Editing
{
    public class ScenePickTests
    {
        [Theory]
        [InlineData(60f, 10f, true)]    // corner
        [InlineData(200f, 100f, true)]  // inside
        [InlineData(390f, 430f, true)]  // far corner
        [InlineData(59.9f, 100f, false)]
        [InlineData(200f, 430.1f, false)]
        public void ThePanelClaimsExactlyItsRectangle(float x, float y, bool over)
        {
            Assert.Equal(over, ScenePick.OverPanel(x, y, 60f, 10f, 330f, 420f));
            Assert.Equal(over ? 0f : ScenePick.NeverPicked, ScenePick.PanelDistance(over));
        }

        [Fact]
        public void AnEmptyPanelClaimsNothing()
        {
            Assert.False(ScenePick.OverPanel(60f, 10f, 60f, 10f, 0f, 0f));
        }

        [Fact]
        public void TheSelectedJointsHandleWinsOverItsDot()
        {
            // Mouse on the dot's centre (distance 0) of the selected joint with handles: no pick.
            Assert.Equal(ScenePick.NeverPicked, ScenePick.DotDistance(0f, overPanel: false, isSelectedWithHandles: true));
            // Any other dot keeps its distance.
            Assert.Equal(0f, ScenePick.DotDistance(0f, overPanel: false, isSelectedWithHandles: false));
            Assert.Equal(3.5f, ScenePick.DotDistance(3.5f, overPanel: false, isSelectedWithHandles: false));
        }

        [Fact]
        public void NoDotIsPickedThroughThePanel()
        {
            Assert.Equal(ScenePick.NeverPicked, ScenePick.DotDistance(0f, overPanel: true, isSelectedWithHandles: false));
        }
    }
}
