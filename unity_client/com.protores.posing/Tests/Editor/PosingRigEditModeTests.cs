// Edit-mode tests of the rig, the editor's solver and the posing tool for the Unity Test
// Framework (Window › General › Test Runner › EditMode). THEY HAVE NOT BEEN RUN: Unity is not on
// this project's machines. They are only compiled, on every build, by the Unity-shaped compile
// check (unity_client/dotnet/ProtoRes.Posing.UnityCompileCheck) against stubs of Unity's API and
// NUnit 3.6.0, which proves they compile, not that they pass. The core's decisions they lean on
// (PosingConnectionOwner, UndoLedger, PosingConnection's drag and one-off solve) are tested
// without Unity by the xunit suite against the real server; what only Unity can show (Undo,
// the editor loop, the tool's life with the selection, AvatarBuilder) is here. Each starts
// from a character built in code (SyntheticHumanoid: no asset needed) and talks to a real
// `protores serve` (EditModeTestServer: PROTORES_TEST_SERVER, else the Project Settings'
// local-server command); without a server they are ignored, with the reason.
#nullable enable
using System;
using System.Collections;
using System.Diagnostics;
using System.Threading.Tasks;
using NUnit.Framework;
using ProtoRes.Posing.Editing;
using ProtoRes.Posing.Editor;
using ProtoRes.Posing.Retargeting;
using ProtoRes.Posing.Session;
using ProtoRes.Posing.Unity;
using UnityEditor;
using UnityEditor.EditorTools;
using UnityEngine;
using UnityEngine.TestTools;
using NVector3 = System.Numerics.Vector3;

namespace ProtoRes.Posing.Tests
{
    public sealed class PosingRigEditModeTests
    {
        // Generous: the first answer may wait for the model's first solve.
        private static readonly TimeSpan WaitLimit = TimeSpan.FromSeconds(30);
        // How far the tests move the left hand's pin (metres, character space).
        private static readonly NVector3 HandMove = new NVector3(0f, 0.15f, 0.15f);

        private SyntheticHumanoid? _character;

        [TearDown]
        public void DestroyCharacter()
        {
            if (Selection.activeObject != null && _character != null && Selection.activeGameObject == _character.Root)
                Selection.activeObject = null;
            _character?.Destroy();
            _character = null;
        }

        [OneTimeTearDown]
        public void StopServer() => EditModeTestServer.Stop();

        [UnityTest]
        public IEnumerator TheRigConnectsInEditModeWithOneHandshake()
        {
            var ready = EditModeTestServer.StartOnce();
            while (!ready.IsCompleted)
                yield return null;
            var rig = NewRig(EditModeTestServer.AddressOrIgnore(ready));

            var connect = rig.ConnectAsync("");
            var deadline = Deadline();
            while (!connect.IsCompleted && deadline.Elapsed < WaitLimit)
                yield return null;

            AssertConnected(rig, connect);
            Assert.AreEqual(1, rig.ConnectionOwner.Attempts, "one connect, one handshake");
            // Asked again while open: the same connection, no new attempt.
            var again = rig.ConnectAsync("");
            Assert.AreEqual(TaskStatus.RanToCompletion, again.Status);
            Assert.AreSame(connect.Result, again.Result);
            Assert.AreEqual(1, rig.ConnectionOwner.Attempts);
        }

        [UnityTest]
        public IEnumerator APinSolvesOnceAndItsAnswerIsApplied()
        {
            var ready = EditModeTestServer.StartOnce();
            while (!ready.IsCompleted)
                yield return null;
            var rig = NewRig(EditModeTestServer.AddressOrIgnore(ready));
            var connect = rig.ConnectAsync("");
            var deadline = Deadline();
            while (!connect.IsCompleted && deadline.Elapsed < WaitLimit)
                yield return null;
            AssertConnected(rig, connect);

            var hand = rig.Binding.TransformOf(HumanBodyBones.LeftHand)!;
            var before = rig.Binding.SceneToCharacter(hand.position).AsNumerics();
            Undo.IncrementCurrentGroup(); // what a click does
            PosingPinData pin;
            using (PosingEdit.Of(rig, "ProtoRes Posing pin LeftHand"))
            {
                pin = rig.AddPinAtCurrentPose(HumanBodyBones.LeftHand, PinKind.Position);
                pin.position = (before + HandMove).AsUnity();
            }
            var tag = PosingEditorSolver.Ledger.LastIssued + 1;
            PosingEditorSolver.SolveNow(rig);

            // The editor loop (PosingEditorSolver's EditorApplication.update) applies the answer.
            deadline = Deadline();
            while ((rig.LastAppliedPose == null || PosingEditorSolver.Ledger.State != UndoGroupState.Idle) && deadline.Elapsed < WaitLimit)
                yield return null;

            Assert.IsNotNull(rig.LastAppliedPose, "no answer applied within " + WaitLimit + "; " + rig.Connection?.Status.LastError);
            Assert.AreEqual(tag, rig.LastAppliedPose!.RequestTag, "the applied answer is the one-off solve's");
            Assert.AreEqual(UndoGroupState.Idle, PosingEditorSolver.Ledger.State, "the click's group closed");
            AssertHandMovedTowards(rig, hand, before, before + HandMove);
        }

        [UnityTest]
        public IEnumerator AStreamedDragIsAppliedAndOneUndoTakesAllOfItBack()
        {
            var ready = EditModeTestServer.StartOnce();
            while (!ready.IsCompleted)
                yield return null;
            var rig = NewRig(EditModeTestServer.AddressOrIgnore(ready));
            var connect = rig.ConnectAsync("");
            var deadline = Deadline();
            while (!connect.IsCompleted && deadline.Elapsed < WaitLimit)
                yield return null;
            AssertConnected(rig, connect);
            var connection = connect.Result;

            // The pin, as its own undo step (no solve: the pose stays as built).
            var hand = rig.Binding.TransformOf(HumanBodyBones.LeftHand)!;
            Undo.IncrementCurrentGroup();
            using (PosingEdit.Of(rig, "ProtoRes Posing pin LeftHand"))
                rig.AddPinAtCurrentPose(HumanBodyBones.LeftHand, PinKind.Position);
            var start = rig.FindPin(HumanBodyBones.LeftHand, PinKind.Position)!.position.AsNumerics();
            var handBefore = hand.position.AsNumerics();
            var hipsBefore = rig.Binding.TransformOf(HumanBodyBones.Hips)!.position.AsNumerics();
            // Unity turns a recorded object into an undo step at the end of the frame: let the
            // pin's step be written into its own group before the drag opens the next one.
            yield return null;

            // The drag, as the tool does it: one group, a request per step on one stream.
            PosingEditorSolver.BeginDrag(rig);
            connection.BeginDrag();
            const int steps = 10;
            for (var step = 1; step <= steps; step++)
            {
                using (PosingEdit.Of(rig, "ProtoRes Posing move pin"))
                    rig.FindPin(HumanBodyBones.LeftHand, PinKind.Position)!.position = (start + HandMove * step / steps).AsUnity();
                connection.Send(rig.BuildPins(), rig.RefineIterations, PosingEditorSolver.Ledger.IssueRequest());
                yield return null;
            }
            var lastTag = PosingEditorSolver.Ledger.LastIssued;
            connection.EndDrag(TimeSpan.Zero);
            PosingEditorSolver.EndDrag();

            // The group settles until the last request's answer is applied (or the settle window ends).
            deadline = Deadline();
            while ((PosingEditorSolver.Ledger.State != UndoGroupState.Idle || rig.LastAppliedPose?.RequestTag != lastTag)
                   && deadline.Elapsed < WaitLimit)
                yield return null;
            Assert.AreEqual(UndoGroupState.Idle, PosingEditorSolver.Ledger.State, "the drag's group closed");
            Assert.IsNotNull(rig.LastAppliedPose, "no answer applied; " + connection.Status.LastError);
            Assert.AreEqual(lastTag, rig.LastAppliedPose!.RequestTag, "the last answer applied is the last request's");
            var counters = connection.Status.Counters;
            Assert.AreEqual((ulong)steps, counters.Sent);
            Assert.IsTrue(counters.IsBalanced, "every request answered, skipped or dropped: " + counters);
            AssertHandMovedTowards(rig, hand, rig.Binding.SceneToCharacter(handBefore.AsUnity()).AsNumerics(), start + HandMove);

            // One undo: the whole drag (pin moves and bones) goes; the pin itself stays.
            Undo.PerformUndo();
            yield return null;
            var pinAfter = rig.FindPin(HumanBodyBones.LeftHand, PinKind.Position);
            Assert.IsNotNull(pinAfter, "one undo took the pin too (the drag was not its own step)");
            Assert.Less(NVector3.Distance(start, pinAfter!.position.AsNumerics()), 1e-5f, "the pin is back where the drag began");
            Assert.Less(NVector3.Distance(handBefore, hand.position.AsNumerics()), 1e-4f, "the hand is back where the drag began");
            Assert.Less(NVector3.Distance(hipsBefore, rig.Binding.TransformOf(HumanBodyBones.Hips)!.position.AsNumerics()), 1e-4f,
                "the hips are back where the drag began");
        }

        [UnityTest]
        public IEnumerator ASelectionChangeKeepsTheConnection()
        {
            var ready = EditModeTestServer.StartOnce();
            while (!ready.IsCompleted)
                yield return null;
            var rig = NewRig(EditModeTestServer.AddressOrIgnore(ready));
            // The tool pins the feet of a rig without pins; pin the hand first so it does not need to.
            using (PosingEdit.Of(rig, "ProtoRes Posing pin LeftHand"))
                rig.AddPinAtCurrentPose(HumanBodyBones.LeftHand, PinKind.Position);

            // Select the character and open the posing tool: it borrows the rig's connection and
            // connects (with the token of Project Settings › ProtoRes Posing, if any: the test
            // server is started without one and does not check it).
            Selection.activeGameObject = rig.gameObject;
            yield return null; // the tool manager learns of the selection on the next update
            if (!TryActivateTool())
                Assert.Ignore("the ProtoRes Posing tool could not be activated (ToolManager refused it: is a Scene view open?)");
            var deadline = Deadline();
            while (rig.Connection == null && deadline.Elapsed < WaitLimit)
                yield return null;
            var first = rig.Connection;
            Assert.IsNotNull(first, "the tool did not connect: " + rig.ConnectionError);
            Assert.AreEqual(1, rig.ConnectionOwner.Attempts);
            Assert.AreEqual(1, rig.ConnectionOwner.Borrowers, "the tool borrows the connection");

            // Select nothing: Unity deactivates and destroys the tool; the connection stays open.
            Selection.activeObject = null;
            for (var frame = 0; frame < 5; frame++)
                yield return null;
            Assert.AreNotEqual(typeof(ProtoResPosingTool), ToolManager.activeToolType, "the tool is gone with the selection");
            Assert.AreEqual(0, rig.ConnectionOwner.Borrowers, "the tool returned its lease");
            Assert.AreSame(first, rig.Connection, "the connection outlives the tool");
            Assert.IsFalse(first!.IsDisposed);

            // Select the character again: a new tool borrows the same connection, no new handshake.
            Selection.activeGameObject = rig.gameObject;
            yield return null;
            Assert.IsTrue(TryActivateTool(), "the tool could be activated once, but not again");
            for (var frame = 0; frame < 5; frame++)
                yield return null;
            Assert.AreSame(first, rig.Connection);
            Assert.AreEqual(1, rig.ConnectionOwner.Attempts, "no second handshake");
            Assert.AreEqual(1, rig.ConnectionOwner.Borrowers);
        }

        private ProtoResPosingRig NewRig(Uri server)
        {
            _character = SyntheticHumanoid.Create("ProtoRes edit-mode test character");
            if (_character.Problem != null)
                Assert.Ignore("No humanoid to pose: " + _character.Problem);
            var rig = _character.Root.AddComponent<ProtoResPosingRig>();
            rig.ServerAddress = server.ToString();
            return rig;
        }

        private static Stopwatch Deadline() => Stopwatch.StartNew();

        private static void AssertConnected(ProtoResPosingRig rig, Task<PosingConnection> connect)
        {
            Assert.IsTrue(connect.IsCompleted, "not connected within " + WaitLimit);
            Assert.AreEqual(TaskStatus.RanToCompletion, connect.Status, "connect failed: " + rig.ConnectionError);
            Assert.AreSame(connect.Result, rig.Connection);
            Assert.IsFalse(rig.IsConnecting);
        }

        // The hand (character space) ends at least half-way from where it was to the pin: the
        // synthetic rig's proportions are not the server skeleton's, so not exactly on it.
        private static void AssertHandMovedTowards(ProtoResPosingRig rig, Transform hand, NVector3 before, NVector3 target)
        {
            var after = rig.Binding.SceneToCharacter(hand.position).AsNumerics();
            var was = NVector3.Distance(before, target);
            var now = NVector3.Distance(after, target);
            Assert.Less(now, 0.5f * was, $"the hand went from {before} to {after}; the pin is at {target}");
        }

        private static bool TryActivateTool()
        {
            try
            {
                ToolManager.SetActiveTool<ProtoResPosingTool>();
            }
            catch (InvalidOperationException)
            {
                // "The current selection does not contain any objects editable by the component tool".
                return false;
            }
            return ToolManager.activeToolType == typeof(ProtoResPosingTool);
        }
    }
}
