#nullable enable
using System;
using System.Collections.Generic;
using System.Threading.Tasks;
using ProtoRes.Posing.Client;
using ProtoRes.Posing.Editing;
using ProtoRes.Posing.Retargeting;
using ProtoRes.Posing.Unity;
using UnityEditor;
using UnityEngine;

namespace ProtoRes.Posing.Editor
{
    /// <summary>
    /// Applies answers to the bones through Undo (so one Ctrl+Z restores them and the Animation
    /// window's record mode keys them), as the core's <see cref="UndoLedger"/> decides: into the
    /// group of the drag or click that asked, as a step of its own when late, never when sent
    /// before the last undo/redo. Runs the one-off solves that follow a click or a slider without
    /// waiting for them. Main thread only.
    /// </summary>
    [InitializeOnLoad]
    public static class PosingEditorSolver
    {
        private static readonly List<ProtoResPosingRig> Tracked = new List<ProtoResPosingRig>();

        static PosingEditorSolver()
        {
            Undo.undoRedoPerformed += OnUndoRedo;
            EditorApplication.update += Pump;
        }

        /// <summary>The editor's one ledger (Unity has one undo stack).</summary>
        public static UndoLedger Ledger { get; } = new UndoLedger(SystemClock.Instance, UndoLedger.DefaultSettleWindow);

        /// <summary>Takes the newest answer, if any, and applies it as the ledger decides; returns whether it applied one.</summary>
        public static bool ApplyPendingWithUndo(ProtoResPosingRig rig)
        {
            if (!rig.TryTakePendingPose(out var pose))
                return false;
            switch (Ledger.Accept(pose.RequestTag))
            {
                case AnswerDecision.DropStale:
                    return false;
                case AnswerDecision.ApplyAsOwnStep:
                    Undo.IncrementCurrentGroup();
                    Undo.SetCurrentGroupName("ProtoRes Posing (late answer)");
                    ApplyWithUndo(rig, pose);
                    return true;
                default:
                    // Into the open group: collapsed onto it when the ledger closes it.
                    ApplyWithUndo(rig, pose);
                    return true;
            }
        }

        /// <summary>
        /// Records the driven bones' Transforms (<see cref="ProtoResPosingRig.DrivenTransforms"/>:
        /// only those a pose writes), writes the pose, and records prefab-instance overrides.
        /// Recorded per applied answer: Unity diffs a recorded object at the end of the frame, so a
        /// change in a later frame without a new record would be missing from undo.
        /// </summary>
        public static void ApplyWithUndo(ProtoResPosingRig rig, RetargetedPose pose)
        {
            var transforms = rig.DrivenTransforms();
            var objects = new UnityEngine.Object[transforms.Count];
            for (var i = 0; i < objects.Length; i++)
                objects[i] = transforms[i];
            Undo.RecordObjects(objects, "ProtoRes Posing");
            rig.ApplyPose(pose);
            foreach (var transform in transforms)
                PrefabUtility.RecordPrefabInstancePropertyModifications(transform);
            SceneView.RepaintAll();
        }

        /// <summary>
        /// Solves the current pins once (unary) without waiting: the change just recorded (in the
        /// current undo group) and its answer become one step, the group kept open for
        /// <see cref="UndoLedger.SettleWindow"/>. No-op when not connected or while dragging.
        /// </summary>
        public static void SolveNow(ProtoResPosingRig rig)
        {
            var connection = rig.Connection;
            if (connection == null || connection.IsDragging)
                return;
            Track(rig);
            var tag = Ledger.IssueRequest();
            Ledger.BeginOneOff(Undo.GetCurrentGroup(), tag);
            try
            {
                // Never resumes on Unity's context; errors land in connection.Status.LastError.
                _ = connection.SolveOnceAsync(rig.BuildPins(), rig.RefineIterations, tag)
                    .ContinueWith(t => { _ = t.Exception; }, TaskContinuationOptions.OnlyOnFaulted);
            }
            catch (Exception error) when (error is ObjectDisposedException || error is ArgumentException || error is InvalidOperationException)
            {
                // Closed (a reload on its way) or pins the joint map refuses: nothing was sent.
            }
        }

        /// <summary>
        /// Before an edit is recorded: closes a group still settling from an earlier interaction
        /// (collapsing it), so the new edit starts its own step.
        /// </summary>
        public static void CloseSettlingGroup()
        {
            if (Ledger.Close(out var group))
                Undo.CollapseUndoOperations(group);
        }

        /// <summary>A drag starts: a fresh undo group for all of it (pin moves and answers).</summary>
        public static void BeginDrag(ProtoResPosingRig rig)
        {
            CloseSettlingGroup();
            if (Ledger.State == UndoGroupState.Dragging)
                return;
            Undo.IncrementCurrentGroup();
            Undo.SetCurrentGroupName("ProtoRes Posing drag");
            Ledger.BeginDrag(Undo.GetCurrentGroup());
            Track(rig);
        }

        /// <summary>The drag ended: its group settles until the answer to its last request, without blocking.</summary>
        public static void EndDrag()
        {
            Ledger.EndDrag();
            CloseIfDue();
        }

        /// <summary>Keeps applying <paramref name="rig"/>'s answers from the editor loop (the inspector's solves too).</summary>
        public static void Track(ProtoResPosingRig rig)
        {
            if (!Tracked.Contains(rig))
                Tracked.Add(rig);
        }

        private static void Pump()
        {
            if (Application.isPlaying)
                return; // the rig applies its own answers in play mode, without Undo
            for (var i = Tracked.Count - 1; i >= 0; i--)
            {
                var rig = Tracked[i];
                if (rig == null)
                {
                    Tracked.RemoveAt(i);
                    continue;
                }
                ApplyPendingWithUndo(rig);
            }
            CloseIfDue();
        }

        private static void CloseIfDue()
        {
            if (Ledger.TryCloseDue(out var group))
                Undo.CollapseUndoOperations(group);
        }

        private static void OnUndoRedo()
        {
            Ledger.UndoRedoPerformed();
            foreach (var rig in Tracked)
                if (rig != null)
                    rig.Connection?.ForgetCurrentPose();
        }
    }
}
