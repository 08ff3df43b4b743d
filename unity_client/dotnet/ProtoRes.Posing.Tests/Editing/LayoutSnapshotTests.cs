// One state snapshot per IMGUI Layout (Runtime/Core/Editing/LayoutSnapshot.cs and the
// snapshot types the panel, inspector and settings page draw from).
using System;
using System.Collections.Generic;
using ProtoRes.Posing.Editing;
using ProtoRes.Posing.Retargeting;
using Xunit;

namespace ProtoRes.Posing.Tests.Editing
{
    public class LayoutSnapshotTests
    {
        private sealed class Box
        {
            public Box(int value) => Value = value;
            public int Value { get; }
        }

        [Fact]
        public void RepaintAndMouseEventsSeeTheStateTheirLayoutSaw()
        {
            var source = 1;
            var snapshot = new LayoutSnapshot<Box>(() => new Box(source));
            Assert.Equal(1, snapshot.For(isLayoutEvent: true).Value);
            source = 2; // a pool thread changed it between Layout and Repaint
            Assert.Equal(1, snapshot.For(isLayoutEvent: false).Value);
            Assert.Equal(1, snapshot.For(isLayoutEvent: false).Value);
            Assert.Equal(1, snapshot.Taken);
            Assert.Equal(2, snapshot.For(isLayoutEvent: true).Value);
            Assert.Equal(2, snapshot.Taken);
        }

        [Fact]
        public void AnEventBeforeAnyLayoutTakesOne()
        {
            var snapshot = new LayoutSnapshot<Box>(() => new Box(5));
            Assert.Equal(5, snapshot.For(isLayoutEvent: false).Value);
            Assert.Equal(1, snapshot.Taken);
        }

        [Fact]
        public void APanelStateWithoutAConnectionSaysSo()
        {
            var state = PosingPanelState.Capture(null, connecting: true, connectionError: "refused", lastApplied: null);
            Assert.False(state.IsConnected);
            Assert.Null(state.Status);
            Assert.True(state.IsConnecting);
            Assert.Equal("refused", state.ConnectionError);
            Assert.Empty(state.UnmetPins);
        }

        [Fact]
        public void APanelStateKeepsTheUnmetPinsOfThePoseItWasTakenFrom()
        {
            var pose = new RetargetedPose(3);
            var pins = new List<PosingPin> { PosingPin.ForPosition("RightHand", default) };
            typeof(RetargetedPose).GetProperty(nameof(RetargetedPose.UnmetPins))!.SetValue(pose, pins);
            var state = PosingPanelState.Capture(null, false, null, pose);
            pins.Clear(); // the snapshot does not change with its source
            Assert.True(state.IsUnmet("RightHand"));
            Assert.True(state.IsUnmet("RightHand", PinKind.Position));
            Assert.False(state.IsUnmet("RightHand", PinKind.Rotation));
            Assert.False(state.IsUnmet("LeftHand"));
        }

        private static Uri Parse(string address) =>
            Uri.TryCreate(address, UriKind.Absolute, out var uri) && (uri.Scheme == "http" || uri.Scheme == "https")
                ? uri
                : throw new FormatException($"'{address}' is not a server address");

        [Fact]
        public void TheSettingsPageChecksWhatWasTyped()
        {
            var good = SettingsPageChecks.Capture("http://127.0.0.1:50051", Parse, "protores serve --port 0");
            Assert.Null(good.AddressError);
            Assert.Null(good.AddressWarning);
            Assert.Null(good.CommandError);

            var local = SettingsPageChecks.Capture("http://localhost:50051", Parse, "protores serve");
            Assert.Contains("127.0.0.1", local.AddressWarning);

            var bad = SettingsPageChecks.Capture("127.0.0.1", Parse, "protores \"unclosed");
            Assert.Contains("not a server address", bad.AddressError);
            Assert.NotNull(bad.CommandError);
        }

        [Fact]
        public void ALocalServerSnapshotWithoutAServerShowsOnlyTheHost()
        {
            var snapshot = LocalServerSnapshot.Capture(null, running: false, startError: "no command", logLines: 60);
            Assert.False(snapshot.HasServer);
            Assert.False(snapshot.IsRunning);
            Assert.Equal("no command", snapshot.StartError);
            Assert.Equal("", snapshot.LogTail);
            Assert.Null(snapshot.Uri);
        }
    }
}
