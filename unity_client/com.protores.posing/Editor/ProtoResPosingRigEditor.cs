#nullable enable
using ProtoRes.Posing.Editing;
using ProtoRes.Posing.Unity;
using UnityEditor;
using UnityEngine;

namespace ProtoRes.Posing.Editor
{
    /// <summary>
    /// The inspector of <see cref="ProtoResPosingRig"/>: settings fields, connection status
    /// (state, model, latency, skipped/dropped, server errors), the exact switch, and every pin
    /// with its looseness slider (showing the tolerance σ = 0.1·λ¹³ in mm or degrees) and weight.
    /// </summary>
    [CustomEditor(typeof(ProtoResPosingRig))]
    public sealed class ProtoResPosingRigEditor : UnityEditor.Editor
    {
        private LayoutSnapshot<PosingPanelState>? _state;

        /// <summary>Repaints while connected, so latency and counters stay live.</summary>
        public override bool RequiresConstantRepaint()
        {
            var rig = target as ProtoResPosingRig;
            return rig != null && (rig.Connection != null || rig.IsConnecting);
        }

        /// <summary>Draws the inspector.</summary>
        public override void OnInspectorGUI()
        {
            var rig = (ProtoResPosingRig)target;
            // One snapshot per Layout: the status changes on pool threads between Layout and Repaint.
            _state ??= new LayoutSnapshot<PosingPanelState>(() => PosingPanelGUI.Capture(target as ProtoResPosingRig));
            var state = _state.For(Event.current.type == EventType.Layout);
            serializedObject.Update();
            EditorGUILayout.PropertyField(serializedObject.FindProperty("serverAddress"));
            EditorGUILayout.PropertyField(serializedObject.FindProperty("exactIterations"));
            EditorGUILayout.PropertyField(serializedObject.FindProperty("followTargetsInPlayMode"));
            EditorGUILayout.PropertyField(serializedObject.FindProperty("jointMapOverrides"), true);
            serializedObject.ApplyModifiedProperties();

            EditorGUILayout.Space();
            EditorGUILayout.LabelField("Connection", EditorStyles.boldLabel);
            PosingPanelGUI.DrawStatus(rig, state);
            PosingPanelGUI.DrawUnmet(state);
            var changed = PosingPanelGUI.DrawExact(rig);

            EditorGUILayout.Space();
            EditorGUILayout.LabelField("Pins", EditorStyles.boldLabel);
            if (rig.Pins.Count == 0)
                EditorGUILayout.HelpBox("No pins. Open the ProtoRes Posing tool (scene view toolbar) and click joint dots.", MessageType.Info);
            foreach (var pin in rig.Pins.ToArray())
                changed |= PosingPanelGUI.DrawPin(rig, pin, state) != PinEdit.None;
            using (new EditorGUILayout.HorizontalScope())
            {
                if (GUILayout.Button("Pin feet"))
                {
                    using (PosingEdit.Of(rig, "ProtoRes Posing pin feet"))
                        rig.PinFeet();
                    changed = true;
                }
                if (GUILayout.Button("Clear pins"))
                {
                    using (PosingEdit.Of(rig, "ProtoRes Posing clear pins"))
                        rig.Pins.Clear();
                }
                if (GUILayout.Button("Rebind rig"))
                    rig.Rebind();
            }
            if (changed)
                PosingEditorSolver.SolveNow(rig);
            try
            {
                EditorGUILayout.LabelField("Rest pose", rig.Binding.RestPoseSource, EditorStyles.wordWrappedMiniLabel);
            }
            catch (System.InvalidOperationException error)
            {
                EditorGUILayout.HelpBox(error.Message, MessageType.Error);
            }
        }
    }
}
