using ProtoRes.Posing.Client;
using Xunit;

namespace ProtoRes.Posing.Tests.Client.Parts
{
    /// <summary>The drag session's one-request slot: latest wins, a resend never beats a newer request.</summary>
    public class LatestWinsSlotTests
    {
        [Fact]
        public void StartsEmpty()
        {
            var slot = new LatestWinsSlot<string>();
            Assert.Equal(0, slot.Count);
            Assert.False(slot.TryTake(out _, out _));
        }

        [Fact]
        public void ANewerItemReplacesTheUnsentOneAndSaysSo()
        {
            var slot = new LatestWinsSlot<string>();
            Assert.False(slot.Put("first", 10));
            Assert.True(slot.Put("second", 20));
            Assert.True(slot.Put("third", 30));
            Assert.Equal(1, slot.Count);
            Assert.True(slot.TryTake(out var item, out var at));
            Assert.Equal("third", item);
            Assert.Equal(30, at);
        }

        [Fact]
        public void TakingEmptiesTheSlot()
        {
            var slot = new LatestWinsSlot<string>();
            slot.Put("only", 5);
            Assert.True(slot.TryTake(out _, out _));
            Assert.Equal(0, slot.Count);
            Assert.False(slot.TryTake(out _, out _));
            Assert.False(slot.Put("next", 6)); // nothing unsent to replace
        }

        [Fact]
        public void PutBackGoesInOnlyWhenNothingNewerWaits()
        {
            var slot = new LatestWinsSlot<string>();
            Assert.True(slot.PutBackIfEmpty("resend", 1));
            Assert.True(slot.TryTake(out var item, out var at));
            Assert.Equal(("resend", 1L), (item, at));

            slot.Put("newer", 7);
            Assert.False(slot.PutBackIfEmpty("resend", 1));
            Assert.True(slot.TryTake(out item, out at));
            Assert.Equal(("newer", 7L), (item, at));
        }
    }
}
