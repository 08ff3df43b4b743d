// The whole wire through the product path (PosingConnection, PoseClient.SolveAsync), against
// the real server: the session's default options survive, unreachable pins are named, the
// request's tag comes back, the unary solve sends current_pose, and an answer to a request
// sent before an undo is dropped by the editor's ledger.
using System;
using System.Collections.Generic;
using System.Linq;
using System.Net.Http;
using System.Numerics;
using System.Threading.Tasks;
using Grpc.Core;
using ProtoRes.Posing.Client;
using ProtoRes.Posing.Editing;
using ProtoRes.Posing.Kinematics;
using ProtoRes.Posing.Retargeting;
using ProtoRes.Posing.Session;
using ProtoRes.Posing.Tests.Client;
using ProtoRes.Posing.Tests.Editing;
using ProtoRes.Posing.Tests.Support;
using Xunit;

namespace ProtoRes.Posing.Tests.Session
{
    public class PosingConnectionWireTests : IClassFixture<PosingConnectionServer>
    {
        private static readonly TimeSpan Generous = TimeSpan.FromSeconds(30);
        private readonly PosingConnectionServer _fixture;

        public PosingConnectionWireTests(PosingConnectionServer fixture) => _fixture = fixture;

        private PoseClientOptions ClientOptions() => new PoseClientOptions
        {
            Address = _fixture.Server.Uri,
            HttpHandler = new SocketsHttpHandler(),
            DisposeHttpHandler = true,
            CallDeadline = Generous,
        };

        private async Task<PosingConnection> ConnectAsync()
        {
            var map = JointMap.CmuDefault;
            using var probe = await PoseClient.ConnectAsync(ClientOptions());
            var rig = SyntheticRigs.FromServerSkeleton(probe.Skeleton, map, new SyntheticRigOptions { Scale = 1.3f });
            return await PosingConnection.ConnectAsync(_fixture.Server.Uri, null, new SocketsHttpHandler(), rig, map);
        }

        // Feet held strictly at rest, the right hand strictly at rest + offset.
        private static List<PosingPin> Pins(HumanoidRig rig, Vector3 handOffset)
        {
            var rest = rig.RestWorldPositions;
            return new List<PosingPin>
            {
                PosingPin.ForPosition("LeftFoot", rest[rig.IndexOf("LeftFoot")]),
                PosingPin.ForPosition("RightFoot", rest[rig.IndexOf("RightFoot")]),
                PosingPin.ForPosition("RightHand", rest[rig.IndexOf("RightHand")] + handOffset),
            };
        }

        [Fact]
        public async Task AStreamedDragKeepsTheSessionsDefaultOptions()
        {
            using var connection = await ConnectAsync();
            connection.BeginDrag();
            var sequence = connection.Send(Pins(connection.Rig, new Vector3(0f, 0.2f, 0.2f)), -1, requestTag: 41);
            Assert.True(connection.EndDrag(Generous), "no answer: " + connection.Status.LastError);
            Assert.True(connection.TryTakePose(out var pose));
            Assert.Equal(sequence, pose.Sequence);
            Assert.Equal(41, pose.RequestTag);
            Assert.NotNull(pose.Source);
            // DragSessionOptions.DefaultOptions has return_global on: Send must not replace it.
            Assert.NotNull(pose.Source!.GlobalPositions);
            Assert.NotNull(pose.Source.GlobalRotations);
            Assert.Equal(connection.Skeleton.JointCount, pose.Source.GlobalPositions!.Count);
            Assert.Equal(0, pose.Source.RefineIterations); // -1 = off reached the server
        }

        [Fact]
        public async Task AOneOffSolveKeepsTheDefaultOptionsAndItsTag()
        {
            using var connection = await ConnectAsync();
            Assert.True(await connection.SolveOnceAsync(Pins(connection.Rig, new Vector3(0f, 0.2f, 0.2f)), -1, requestTag: 9));
            Assert.True(connection.TryTakePose(out var pose));
            Assert.Equal(9, pose.RequestTag);
            Assert.NotNull(pose.Source!.GlobalPositions);
            Assert.Empty(pose.UnmetPins);
            Assert.Empty(PosingPanelState.Capture(connection, false, null, pose).UnmetPins);
            connection.Dispose();
            Assert.False(PosingPanelState.Capture(connection, false, null, pose).IsConnected);
        }

        [Fact]
        public async Task AnUnreachablePinIsNamedInTheAnswer()
        {
            using var connection = await ConnectAsync();
            // The hand three metres above its rest point, feet strictly on the floor: out of reach.
            var pins = Pins(connection.Rig, new Vector3(0f, 3f, 0f));
            Assert.True(await connection.SolveOnceAsync(pins, 30, requestTag: 1), connection.Status.LastError);
            Assert.True(connection.TryTakePose(out var pose));
            Assert.Contains(2, pose.UnmetEffectors);
            Assert.Contains(pose.UnmetPins, pin => pin.Bone == "RightHand" && pin.Kind == PinKind.Position);
            Assert.DoesNotContain(pose.UnmetPins, pin => pin.Bone == "LeftFoot");
            Assert.Equal(pose.UnmetEffectors.ToArray(), pose.Source!.UnmetEffectors.ToArray());
            // What the panel and the dots draw from.
            var state = PosingPanelState.Capture(connection, false, null, pose);
            Assert.True(state.IsConnected);
            Assert.True(state.IsUnmet("RightHand", PinKind.Position));
            Assert.False(state.IsUnmet("LeftFoot"));

            // The same on the stream.
            connection.BeginDrag();
            connection.Send(pins, 30, requestTag: 2);
            Assert.True(connection.EndDrag(Generous), connection.Status.LastError);
            Assert.True(connection.TryTakePose(out var streamed));
            Assert.Equal(2, streamed.RequestTag);
            Assert.Contains(streamed.UnmetPins, pin => pin.Bone == "RightHand");
        }

        [Fact]
        public async Task ARefinementTheServerWouldRefuseThrowsBeforeADragOpens()
        {
            using var connection = await ConnectAsync();
            var pins = Pins(connection.Rig, new Vector3(0f, 0.2f, 0.2f));
            var error = Assert.Throws<ArgumentOutOfRangeException>(() => connection.Send(pins, SolveSettings.MaxRefineIterations + 1));
            Assert.Equal("refineIterations", error.ParamName);
            Assert.False(connection.IsDragging);
            await Assert.ThrowsAsync<ArgumentOutOfRangeException>(() => connection.SolveOnceAsync(pins, -2));
            Assert.Null(connection.Status.LastError);
        }

        [Fact]
        public async Task TheUnarySolveSendsCurrentPose()
        {
            using var client = await PoseClient.ConnectAsync(ClientOptions());
            var effectors = Poses.Reach(0.5);
            var refined = new SolveSettings(returnGlobal: true, refineIterations: 30);
            var first = await client.SolveAsync(effectors, refined);
            // A well-formed current pose is accepted and refined from ...
            var again = await client.SolveAsync(effectors, refined, first);
            Assert.Equal(first.LocalRotations.Count, again.LocalRotations.Count);
            // ... and a malformed one is refused by the server: proof that it was sent.
            var broken = new SolvedPose(0, 0, Vector3.Zero, new[] { Quaternion.Identity });
            var error = await Assert.ThrowsAsync<PoseServiceException>(() => client.SolveAsync(effectors, refined, broken));
            Assert.Equal(StatusCode.InvalidArgument, error.StatusCode);
        }

        [Fact]
        public async Task AnAnswerToARequestSentBeforeAnUndoIsDroppedByTheLedger()
        {
            using var connection = await ConnectAsync();
            var ledger = new UndoLedger(new SteppingClock(), UndoLedger.DefaultSettleWindow);
            var before = ledger.IssueRequest();
            ledger.BeginOneOff(1, before);
            var solve = connection.SolveOnceAsync(Pins(connection.Rig, new Vector3(0f, 0.2f, 0.2f)), -1, before);
            ledger.UndoRedoPerformed(); // Ctrl+Z while the answer is on its way
            Assert.True(await solve);
            Assert.True(connection.TryTakePose(out var late));
            Assert.Equal(AnswerDecision.DropStale, ledger.Accept(late.RequestTag));

            var after = ledger.IssueRequest();
            ledger.BeginOneOff(2, after);
            Assert.True(await connection.SolveOnceAsync(Pins(connection.Rig, new Vector3(0f, 0.1f, 0.2f)), -1, after));
            Assert.True(connection.TryTakePose(out var fresh));
            Assert.Equal(AnswerDecision.ApplyInGroup, ledger.Accept(fresh.RequestTag));
            Assert.True(ledger.TryCloseDue(out var group));
            Assert.Equal(2, group);
        }
    }
}
