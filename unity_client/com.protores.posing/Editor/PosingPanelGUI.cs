#nullable enable
using System;
using System.Collections.Generic;
using ProtoRes.Posing.Editing;
using ProtoRes.Posing.Session;
using ProtoRes.Posing.Kinematics;
using ProtoRes.Posing.Retargeting;
using ProtoRes.Posing.Unity;
using UnityEditor;
using UnityEngine;

namespace ProtoRes.Posing.Editor
{
    /// <summary>
    /// The controls shared by the inspector and the scene-view panel: connection status, the
    /// exact switch, and one pin's enabled / looseness / weight controls.
    /// </summary>
    public static class PosingPanelGUI
    {
        /// <summary>"σ = 12.3 mm" for positions, "σ = 4.1°" for rotations and look-at, "strict" at 0.</summary>
        public static string ToleranceText(PinKind kind, float looseness)
        {
            var sigma = ToleranceCurve.ToleranceFromSlider(Mathf.Clamp01(looseness));
            if (sigma <= 0f)
                return "strict";
            return kind == PinKind.Position
                ? $"σ = {sigma * 1000f:0.##} mm"
                : $"σ = {sigma * (180f / Mathf.PI):0.##}°";
        }

        /// <summary>The state the panel and inspector draw from, taken once per Layout event (<see cref="LayoutSnapshot{T}"/>).</summary>
        public static PosingPanelState Capture(ProtoResPosingRig? rig)
        {
            if (rig == null)
                return PosingPanelState.Capture(null, false, null, null);
            return PosingPanelState.Capture(rig.Connection, rig.IsConnecting, rig.ConnectionError, rig.LastAppliedPose);
        }

        /// <summary>Connection state, model, latency, counters, the last server error, and connect buttons, from one snapshot.</summary>
        public static void DrawStatus(ProtoResPosingRig rig, PosingPanelState state)
        {
            var status = state.Status;
            if (status == null)
            {
                EditorGUILayout.LabelField("Server", state.IsConnecting ? "connecting…" : "not connected");
                if (!string.IsNullOrEmpty(state.ConnectionError))
                    EditorGUILayout.HelpBox(state.ConnectionError, MessageType.Error);
                using (new EditorGUI.DisabledScope(state.IsConnecting))
                {
                    if (GUILayout.Button("Connect"))
                        _ = rig.ConnectAsync().ContinueWith(t => { _ = t.Exception; }, System.Threading.Tasks.TaskContinuationOptions.OnlyOnFaulted);
                }
                return;
            }
            EditorGUILayout.LabelField("Server", status.State + " · " + SafeAddress(rig));
            EditorGUILayout.LabelField("Model", status.ModelId);
            EditorGUILayout.LabelField("Latency", status.LatencyMilliseconds < 0 ? "–" : $"{status.LatencyMilliseconds:0.0} ms");
            EditorGUILayout.LabelField("Last drag", $"sent {status.Sent} · answered {status.Answered} · skipped {status.Skipped} · dropped {status.Dropped}");
            if (!string.IsNullOrEmpty(status.LastError))
                EditorGUILayout.HelpBox(status.LastError, MessageType.Error);
            if (GUILayout.Button("Disconnect"))
                rig.Disconnect();
        }

        private static string SafeAddress(ProtoResPosingRig rig)
        {
            try
            {
                return rig.EffectiveServerAddress.ToString();
            }
            catch (FormatException error)
            {
                return error.Message;
            }
        }

        /// <summary>The pins the pose on screen could not reach (server's <c>unmet_effectors</c>), if any.</summary>
        public static void DrawUnmet(PosingPanelState state)
        {
            if (state.UnmetPins.Count == 0)
                return;
            var names = new List<string>(state.UnmetPins.Count);
            foreach (var pin in state.UnmetPins)
                names.Add(pin.Bone + " · " + pin.Kind);
            EditorGUILayout.HelpBox("Out of reach (met as closely as the other pins allow): " + string.Join(", ", names),
                MessageType.Warning);
        }

        /// <summary>The exact switch (refinement); returns true when changed (already recorded for Undo).</summary>
        public static bool DrawExact(ProtoResPosingRig rig)
        {
            EditorGUI.BeginChangeCheck();
            var exact = EditorGUILayout.Toggle(new GUIContent("Exact", "Refine so strict pins are met exactly (slower)"), rig.Exact);
            if (!EditorGUI.EndChangeCheck())
                return false;
            using (PosingEdit.Of(rig, "ProtoRes Posing exact"))
                rig.Exact = exact;
            return true;
        }

        /// <summary>
        /// One pin: enabled, looseness slider (with the tolerance it means) and weight. Returns
        /// Changed, Removed or None; changes are recorded for Undo on the rig.
        /// </summary>
        public static PinEdit DrawPin(ProtoResPosingRig rig, PosingPinData pin, PosingPanelState state)
        {
            var edit = PinEdit.None;
            using (new EditorGUILayout.HorizontalScope())
            {
                EditorGUI.BeginChangeCheck();
                var unreachable = state.IsUnmet(pin.bone.ToString(), pin.kind) ? "  (out of reach)" : "";
                var enabled = EditorGUILayout.ToggleLeft(pin.bone + " · " + pin.kind + unreachable, pin.enabled);
                if (EditorGUI.EndChangeCheck())
                {
                    using (PosingEdit.Of(rig, "ProtoRes Posing pin"))
                        pin.enabled = enabled;
                    edit = PinEdit.Changed;
                }
                if (GUILayout.Button(new GUIContent("×", "Unpin"), GUILayout.Width(22f)))
                    edit = PinEdit.Removed;
            }
            if (edit == PinEdit.Removed)
            {
                using (PosingEdit.Of(rig, "ProtoRes Posing unpin"))
                    rig.Pins.Remove(pin);
                return edit;
            }
            using (new EditorGUI.IndentLevelScope())
            {
                EditorGUI.BeginChangeCheck();
                var target = (Transform?)EditorGUILayout.ObjectField("Target", pin.target, typeof(Transform), true);
                var looseness = EditorGUILayout.Slider(new GUIContent("Looseness λ", "0 = strict; σ = 0.1·λ¹³"), pin.looseness, 0f, 1f);
                EditorGUILayout.LabelField(" ", ToleranceText(pin.kind, looseness));
                var weight = EditorGUILayout.Slider("Weight", pin.weight, 0f, 1f);
                if (EditorGUI.EndChangeCheck())
                {
                    using (PosingEdit.Of(rig, "ProtoRes Posing pin"))
                    {
                        pin.target = target;
                        pin.looseness = looseness;
                        pin.weight = weight;
                    }
                    edit = PinEdit.Changed;
                }
            }
            return edit;
        }
    }
}
