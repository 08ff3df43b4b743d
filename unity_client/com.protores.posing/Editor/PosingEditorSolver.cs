#nullable enable
using System;
using ProtoRes.Posing.Session;
using ProtoRes.Posing.Retargeting;
using ProtoRes.Posing.Unity;
using UnityEditor;
using UnityEngine;

namespace ProtoRes.Posing.Editor
{
    /// <summary>
    /// Applies answers to the bones through Undo (so one Ctrl+Z restores them and the Animation
    /// window's record mode keys them), and runs the one-off solves that follow a click or a slider.
    /// Main thread only.
    /// </summary>
    public static class PosingEditorSolver
    {
        /// <summary>How long a click or slider change waits for its answer, so the pose lands in the same undo step.</summary>
        public static readonly TimeSpan OneOffWait = TimeSpan.FromMilliseconds(300);

        /// <summary>Takes the newest answer, if any, and applies it with Undo; returns whether it did.</summary>
        public static bool ApplyPendingWithUndo(ProtoResPosingRig rig)
        {
            if (!rig.TryTakePendingPose(out var pose))
                return false;
            ApplyWithUndo(rig, pose);
            return true;
        }

        /// <summary>Records the bone Transforms, writes the pose, and records prefab-instance overrides.</summary>
        public static void ApplyWithUndo(ProtoResPosingRig rig, RetargetedPose pose)
        {
            var transforms = rig.Binding.Transforms;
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
        /// Solves the current pins once (unary) and, if the answer comes within
        /// <see cref="OneOffWait"/>, applies it in the current undo group; a later answer is applied
        /// by the tool's update loop as its own step. No-op when not connected.
        /// </summary>
        public static void SolveNow(ProtoResPosingRig rig)
        {
            var connection = rig.Connection;
            if (connection == null || connection.IsDragging)
                return;
            try
            {
                // SolveOnceAsync never resumes on Unity's context, so this wait cannot deadlock.
                connection.SolveOnceAsync(rig.BuildPins(), rig.RefineIterations).Wait(OneOffWait);
            }
            catch (AggregateException)
            {
                // The error is in connection.Status.LastError, shown by the panel.
            }
            catch (ObjectDisposedException)
            {
                return;
            }
            ApplyPendingWithUndo(rig);
        }
    }
}
