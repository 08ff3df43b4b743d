#nullable enable
using System;
using System.Collections.Generic;
using ProtoRes.Posing.Editing;
using ProtoRes.Posing.Session;
using ProtoRes.Posing.Retargeting;
using ProtoRes.Posing.Unity;
using UnityEditor;
using UnityEditor.EditorTools;
using UnityEngine;

namespace ProtoRes.Posing.Editor
{
    /// <summary>
    /// The scene-view posing tool for <see cref="ProtoResPosingRig"/>: joint dots (click an
    /// unpinned dot to pin it where it is and select it; click the selected dot to unpin it;
    /// click another pinned dot to select it), the selected bone's handles (position, rotation,
    /// look-at target with a line), and a small panel. Dragging a handle streams requests; the
    /// whole drag (pins and bones) is one undo step. Opening the tool on a rig with no pins pins
    /// both feet (position and rotation).
    /// </summary>
    /// <remarks>
    /// The tool only borrows the rig's connection (<see cref="ProtoResPosingRig.ConnectionOwner"/>):
    /// Unity destroys and re-creates it on every inspector rebuild (each selection change), so it
    /// never disconnects; the rig closes the connection when it is disabled or destroyed, on its
    /// Disconnect button, or after the owner's idle timeout once no tool borrows it. It does
    /// nothing in play mode, where the rig's own LateUpdate applies answers.
    /// </remarks>
    [EditorTool("ProtoRes Posing", typeof(ProtoResPosingRig))]
    public sealed class ProtoResPosingTool : EditorTool
    {
        // Clear of the Tools overlay docked at the left edge by default.
        private static readonly Rect PanelArea = new Rect(60f, 10f, 330f, 420f);
        private static readonly Color FreeDot = new Color(0.85f, 0.85f, 0.85f, 0.9f);
        private static readonly Color PinnedDot = new Color(1f, 0.55f, 0.1f, 1f);
        private static readonly Color ActiveDot = new Color(1f, 0.9f, 0.1f, 1f);
        private static readonly Color UnreachableDot = new Color(0.95f, 0.15f, 0.15f, 1f);
        private static readonly Color LookLine = new Color(0.3f, 0.8f, 1f, 1f);

        private ProtoResPosingRig? _rig;
        private HumanBodyBones? _activeBone;
        private bool _dragging;
        private LayoutSnapshot<PosingPanelState>? _panelState;
        // The panel box as last drawn (GUI coordinates); until then the whole area.
        private Rect _panelRect = PanelArea;
        // What the panel draws, frozen at each Layout: a click on a dot (or a drag's error) changes
        // these before the panel is drawn in the same event, and IMGUI needs Layout's controls.
        private HumanBodyBones? _panelBone;
        private PosingPinData[] _panelPins = Array.Empty<PosingPinData>();
        private string? _panelError;
        private string? _toolError;
        private volatile bool _repaintRequested;
        private PosingConnection? _watched;
        private IDisposable? _lease;
        // Bumped by every Attach and Detach: a connect that finishes later knows it is stale.
        private int _activation;

        /// <summary>The tool's toolbar entry.</summary>
        public override GUIContent toolbarIcon => new GUIContent("ProtoRes", "ProtoRes Posing: pin joints and drag");

        /// <summary>Opens (not in play mode): pins the feet on a rig without pins, borrows the rig's connection (connecting if needed), starts applying answers.</summary>
        public override void OnActivated()
        {
            // Unity re-activates the tool after entering play mode; there the rig's LateUpdate
            // drives the pose, and the tool would compete with it and record Undo.
            if (EditorApplication.isPlaying)
                return;
            EditorApplication.update += OnEditorUpdate;
            Attach(target as ProtoResPosingRig);
        }

        /// <summary>Closes: finishes a drag in progress and returns the borrowed connection, which stays open.</summary>
        public override void OnWillBeDeactivated()
        {
            EditorApplication.update -= OnEditorUpdate;
            Detach();
        }

        private void Attach(ProtoResPosingRig? rig)
        {
            _activation++;
            _rig = rig;
            _activeBone = null;
            _toolError = null;
            if (rig == null)
                return;
            var pinned = false;
            try
            {
                if (rig.Pins.Count == 0)
                {
                    using (PosingEdit.Of(rig, "ProtoRes Posing pin feet"))
                        rig.PinFeet();
                    pinned = true;
                }
            }
            catch (InvalidOperationException error)
            {
                _toolError = error.Message;
                return;
            }
            _lease = rig.ConnectionOwner.Borrow();
            Connect(rig, pinned);
        }

        private void Detach()
        {
            _activation++;
            var rig = _rig;
            if (rig != null && _dragging)
                EndDrag(rig);
            // Not rig.Disconnect(): the next tool instance (a selection change away) borrows it again.
            _lease?.Dispose();
            _lease = null;
            Unwatch();
            _rig = null;
        }

        private void Connect(ProtoResPosingRig rig, bool pinsChanged)
        {
            var activation = _activation;
            // Already open (the tool was re-created): the pose on screen is its answer; no solve needed.
            var alreadyOpen = rig.Connection != null;
            rig.ConnectAsync(ProtoResPosingSettings.Token).ContinueWith(task =>
            {
                // Unity's context: back on the main thread. The tool may since have been deactivated,
                // re-attached or destroyed (`this == null`: a destroyed ScriptableObject is fake null).
                _ = task.Exception;
                if (this == null || activation != _activation || rig == null)
                    return;
                if (task.Status == System.Threading.Tasks.TaskStatus.RanToCompletion)
                {
                    Watch(task.Result);
                    if (!alreadyOpen || pinsChanged)
                        PosingEditorSolver.SolveNow(rig);
                }
                SceneView.RepaintAll();
            }, System.Threading.Tasks.TaskScheduler.FromCurrentSynchronizationContext());
        }

        private void Watch(PosingConnection connection)
        {
            Unwatch();
            _watched = connection;
            connection.Changed += OnConnectionChanged;
        }

        private void Unwatch()
        {
            if (_watched != null)
                _watched.Changed -= OnConnectionChanged;
            _watched = null;
        }

        // Pool thread: only flag; the main thread repaints.
        private void OnConnectionChanged() => _repaintRequested = true;

        private void OnEditorUpdate()
        {
            var rig = _rig;
            // Play mode (entered with the tool active, without a domain reload): the rig drives itself.
            if (rig == null || EditorApplication.isPlaying)
                return;
            // A handle let go outside the scene view never delivers MouseUp to us.
            // ... nor does an undo in the middle of a drag (the ledger forgot the drag's group).
            if (_dragging && (GUIUtility.hotControl == 0 || PosingEditorSolver.Ledger.State != UndoGroupState.Dragging))
                EndDrag(rig);
            var applied = PosingEditorSolver.ApplyPendingWithUndo(rig);
            if (applied || _repaintRequested)
            {
                _repaintRequested = false;
                SceneView.RepaintAll();
            }
        }

        /// <summary>Draws dots, handles and the panel; streams while a handle is dragged.</summary>
        public override void OnToolGUI(EditorWindow window)
        {
            if (!(window is SceneView) || EditorApplication.isPlaying)
                return;
            var rig = target as ProtoResPosingRig;
            if (rig == null)
                return;
            if (rig != _rig)
            {
                // The selection moved to another rig while the tool stayed active.
                Detach();
                Attach(rig);
            }
            var evt = Event.current;
            // One snapshot per Layout, reused by the Repaint and mouse events after it (IMGUI
            // needs the same controls in each); the rig is read through a field so the snapshot
            // follows a rig switch.
            _panelState ??= new LayoutSnapshot<PosingPanelState>(() => PosingPanelGUI.Capture(_rig));
            var state = _panelState.For(evt.type == EventType.Layout);
            if (evt.type == EventType.Layout)
            {
                _panelBone = _activeBone;
                _panelPins = _activeBone.HasValue ? rig.Pins.FindAll(pin => pin.bone == _activeBone.Value).ToArray() : Array.Empty<PosingPinData>();
                _panelError = _toolError;
            }
            var mouse = evt.mousePosition;
            var overPanel = ScenePick.OverPanel(mouse.x, mouse.y, _panelRect.x, _panelRect.y, _panelRect.width, _panelRect.height);
            HumanoidRigBinding binding;
            try
            {
                binding = rig.Binding;
            }
            catch (InvalidOperationException error)
            {
                _toolError = error.Message;
                DrawPanel(rig, state, overPanel);
                return;
            }

            DrawDots(rig, binding, state, overPanel);
            if (_activeBone.HasValue)
                DrawActiveHandles(rig, binding, _activeBone.Value);

            if (_dragging && evt.rawType == EventType.MouseUp)
                EndDrag(rig);

            DrawPanel(rig, state, overPanel);
        }

        private void DrawDots(ProtoResPosingRig rig, HumanoidRigBinding binding, PosingPanelState state, bool overPanel)
        {
            var evt = Event.current;
            for (var i = 0; i < binding.Transforms.Count; i++)
            {
                var bone = binding.Bones[i];
                // Only joints the map can pin get a dot (no fingers, eyes, jaw ...).
                if (!rig.CanPin(bone, PinKind.Position) && !HasPins(rig, bone))
                    continue;
                var position = binding.Transforms[i].position;
                var size = HandleUtility.GetHandleSize(position) * 0.06f;
                var id = GUIUtility.GetControlID(FocusType.Passive);
                switch (evt.GetTypeForControl(id))
                {
                    case EventType.Layout:
                        // The selected joint's handles sit on its dot: they win (no accidental unpin).
                        var selectedWithHandles = _activeBone == bone && HasEnabledPins(rig, bone);
                        HandleUtility.AddControl(id, ScenePick.DotDistance(HandleUtility.DistanceToCircle(position, size), overPanel, selectedWithHandles));
                        break;
                    case EventType.MouseDown:
                        if (HandleUtility.nearestControl == id && evt.button == 0 && !evt.alt)
                        {
                            OnDotClicked(rig, bone);
                            evt.Use();
                        }
                        break;
                    case EventType.Repaint:
                        var pinned = HasPins(rig, bone);
                        Handles.color = state.IsUnmet(bone.ToString()) ? UnreachableDot
                            : _activeBone == bone ? ActiveDot
                            : pinned ? PinnedDot : FreeDot;
                        Handles.DotHandleCap(id, position, Quaternion.identity, pinned ? size * 1.3f : size, EventType.Repaint);
                        break;
                }
            }
        }

        private static bool HasPins(ProtoResPosingRig rig, HumanBodyBones bone)
        {
            foreach (var pin in rig.Pins)
                if (pin.bone == bone)
                    return true;
            return false;
        }

        private static bool HasEnabledPins(ProtoResPosingRig rig, HumanBodyBones bone)
        {
            foreach (var pin in rig.Pins)
                if (pin.bone == bone && pin.enabled)
                    return true;
            return false;
        }

        private void OnDotClicked(ProtoResPosingRig rig, HumanBodyBones bone)
        {
            if (HasPins(rig, bone))
            {
                if (_activeBone != bone)
                {
                    _activeBone = bone;
                    return;
                }
                // Reached only when the selected joint shows no handle (its pins are disabled).
                using (PosingEdit.Of(rig, "ProtoRes Posing unpin " + bone))
                    rig.Pins.RemoveAll(pin => pin.bone == bone);
                _activeBone = null;
            }
            else
            {
                using (PosingEdit.Of(rig, "ProtoRes Posing pin " + bone))
                    rig.AddPinAtCurrentPose(bone, PinKind.Position);
                _activeBone = bone;
            }
            // The pose follows in the same undo step, applied when the answer comes.
            PosingEditorSolver.SolveNow(rig);
        }

        private void DrawActiveHandles(ProtoResPosingRig rig, HumanoidRigBinding binding, HumanBodyBones bone)
        {
            var boneTransform = binding.TransformOf(bone);
            if (boneTransform == null)
                return;
            var pins = new List<PosingPinData>();
            foreach (var pin in rig.Pins)
                if (pin.bone == bone && pin.enabled)
                    pins.Add(pin);
            foreach (var pin in pins)
            {
                switch (pin.kind)
                {
                    case PinKind.Position:
                    {
                        var scene = pin.target != null ? pin.target.position : binding.CharacterToScene(pin.position);
                        var handleRotation = Tools.pivotRotation == PivotRotation.Local ? boneTransform.rotation : Quaternion.identity;
                        EditorGUI.BeginChangeCheck();
                        var moved = Handles.PositionHandle(scene, handleRotation);
                        if (EditorGUI.EndChangeCheck())
                        {
                            BeginDragIfNeeded(rig);
                            if (pin.target != null)
                            {
                                using (PosingEdit.Of(pin.target, "ProtoRes Posing move target"))
                                    pin.target.position = moved;
                            }
                            else
                            {
                                using (PosingEdit.Of(rig, "ProtoRes Posing move pin"))
                                    pin.position = binding.SceneToCharacter(moved);
                            }
                            Stream(rig);
                        }
                        break;
                    }
                    case PinKind.Rotation:
                    {
                        var scene = pin.target != null ? pin.target.rotation : binding.CharacterToScene(pin.rotation);
                        EditorGUI.BeginChangeCheck();
                        // RotationHandle takes (rotation, position): the reverse of PositionHandle.
                        var turned = Handles.RotationHandle(scene, boneTransform.position);
                        if (EditorGUI.EndChangeCheck())
                        {
                            BeginDragIfNeeded(rig);
                            if (pin.target != null)
                            {
                                using (PosingEdit.Of(pin.target, "ProtoRes Posing turn target"))
                                    pin.target.rotation = turned;
                            }
                            else
                            {
                                using (PosingEdit.Of(rig, "ProtoRes Posing turn pin"))
                                    pin.rotation = binding.SceneToCharacter(turned);
                            }
                            Stream(rig);
                        }
                        break;
                    }
                    case PinKind.LookAt:
                    {
                        var scene = pin.target != null ? pin.target.position : binding.CharacterToScene(pin.lookAtPosition);
                        Handles.color = LookLine;
                        Handles.DrawDottedLine(boneTransform.position, scene, 4f);
                        EditorGUI.BeginChangeCheck();
                        var moved = Handles.PositionHandle(scene, Quaternion.identity);
                        if (EditorGUI.EndChangeCheck())
                        {
                            BeginDragIfNeeded(rig);
                            if (pin.target != null)
                            {
                                using (PosingEdit.Of(pin.target, "ProtoRes Posing move look target"))
                                    pin.target.position = moved;
                            }
                            else
                            {
                                using (PosingEdit.Of(rig, "ProtoRes Posing move look target"))
                                    pin.lookAtPosition = binding.SceneToCharacter(moved);
                            }
                            Stream(rig);
                        }
                        break;
                    }
                }
            }
        }

        private void BeginDragIfNeeded(ProtoResPosingRig rig)
        {
            if (_dragging)
                return;
            _dragging = true;
            // One group for the whole drag: every pin change and every applied answer, collapsed at the end.
            PosingEditorSolver.BeginDrag(rig);
            try
            {
                rig.Connection?.BeginDrag();
            }
            catch (ObjectDisposedException)
            {
                // Closed (domain reload on its way); the drag still moves the pins.
            }
        }

        private void Stream(ProtoResPosingRig rig)
        {
            var connection = rig.Connection;
            if (connection == null)
                return;
            try
            {
                connection.Send(rig.BuildPins(), rig.RefineIterations, PosingEditorSolver.Ledger.IssueRequest());
                _toolError = null;
            }
            catch (Exception error) when (error is ArgumentException || error is InvalidOperationException || error is ObjectDisposedException)
            {
                _toolError = error.Message;
            }
        }

        private void EndDrag(ProtoResPosingRig rig)
        {
            _dragging = false;
            // No wait on the main thread: the drag's group stays open a moment for the last answer,
            // which the editor loop applies into it when it comes.
            rig.Connection?.EndDrag(TimeSpan.Zero);
            PosingEditorSolver.EndDrag();
        }

        private void DrawPanel(ProtoResPosingRig rig, PosingPanelState state, bool overPanel)
        {
            var evt = Event.current;
            // Claim the mouse over the panel (registered last, so it wins ties at distance 0):
            // rect selection, dots and handles behind it then ignore the click.
            var panelId = GUIUtility.GetControlID(FocusType.Passive);
            var panelEvent = evt.GetTypeForControl(panelId);
            if (panelEvent == EventType.Layout)
                HandleUtility.AddControl(panelId, ScenePick.PanelDistance(overPanel));
            Handles.BeginGUI();
            GUILayout.BeginArea(PanelArea);
            using (new GUILayout.VerticalScope(EditorStyles.helpBox))
            {
                GUILayout.Label("ProtoRes Posing", EditorStyles.boldLabel);
                if (!string.IsNullOrEmpty(_panelError))
                    EditorGUILayout.HelpBox(_panelError, MessageType.Warning);
                PosingPanelGUI.DrawStatus(rig, state);
                if (rig.Connection != null && _watched != rig.Connection)
                    Watch(rig.Connection);
                PosingPanelGUI.DrawUnmet(state);
                if (PosingPanelGUI.DrawExact(rig))
                    PosingEditorSolver.SolveNow(rig);
                if (_panelBone.HasValue)
                    DrawActiveBoneControls(rig, _panelBone.Value, state);
                else
                    GUILayout.Label("Click a joint dot to pin it.", EditorStyles.miniLabel);
            }
            if (evt.type == EventType.Repaint)
            {
                var box = GUILayoutUtility.GetLastRect();
                _panelRect = new Rect(PanelArea.x + box.x, PanelArea.y + box.y, box.width, box.height);
            }
            GUILayout.EndArea();
            Handles.EndGUI();
            // A click on the panel's background (not on one of its controls) goes nowhere else.
            if (evt.GetTypeForControl(panelId) == EventType.MouseDown && HandleUtility.nearestControl == panelId)
                evt.Use();
        }

        private void DrawActiveBoneControls(ProtoResPosingRig rig, HumanBodyBones bone, PosingPanelState state)
        {
            EditorGUILayout.Space();
            GUILayout.Label(bone.ToString(), EditorStyles.boldLabel);
            var changed = false;
            foreach (var pin in _panelPins)
                changed |= PosingPanelGUI.DrawPin(rig, pin, state) != PinEdit.None;
            using (new EditorGUILayout.HorizontalScope())
            {
                foreach (PinKind kind in Enum.GetValues(typeof(PinKind)))
                {
                    using (new EditorGUI.DisabledScope(rig.FindPin(bone, kind) != null || !rig.CanPin(bone, kind)))
                    {
                        if (GUILayout.Button("+ " + kind))
                        {
                            using (PosingEdit.Of(rig, "ProtoRes Posing pin " + bone))
                                rig.AddPinAtCurrentPose(bone, kind);
                            changed = true;
                        }
                    }
                }
            }
            if (changed)
                PosingEditorSolver.SolveNow(rig);
        }
    }
}
