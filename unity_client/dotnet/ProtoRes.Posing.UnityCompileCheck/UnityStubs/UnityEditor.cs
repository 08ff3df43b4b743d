// Compile check only: declarations written from Unity's public docs and the signatures in its C#
// reference source (2022.3); never shipped; proves nothing about Unity's behaviour.
// Only the members the ProtoRes Unity layer uses, each method with ALL its public overloads
// (so overload resolution and ambiguities match Unity's); every body throws. See ../README.md.
#pragma warning disable CS0067, CS0660, CS0661, CS8618, CS1591
using System;
using System.Collections.Generic;
using UnityEngine;
using UnityEngine.UIElements;
using Object = UnityEngine.Object;

namespace UnityEditor
{
    public class Editor : ScriptableObject
    {
        public Object target => throw new NotImplementedException("compile-check stub");
        public SerializedObject serializedObject => throw new NotImplementedException("compile-check stub");
        public virtual void OnInspectorGUI() => throw new NotImplementedException("compile-check stub");
        public virtual bool RequiresConstantRepaint() => throw new NotImplementedException("compile-check stub");
    }

    [AttributeUsage(AttributeTargets.Class)]
    public sealed class CustomEditor : Attribute
    {
        public CustomEditor(Type inspectedType) => throw new NotImplementedException("compile-check stub");
        public CustomEditor(Type inspectedType, bool editorForChildClasses) => throw new NotImplementedException("compile-check stub");
    }

    public class SerializedObject
    {
        public void Update() => throw new NotImplementedException("compile-check stub");
        public bool ApplyModifiedProperties() => throw new NotImplementedException("compile-check stub");
        public SerializedProperty FindProperty(string propertyPath) => throw new NotImplementedException("compile-check stub");
    }

    public class SerializedProperty
    {
    }

    public class EditorWindow : ScriptableObject
    {
    }

    public class SearchableEditorWindow : EditorWindow
    {
    }

    public class SceneView : SearchableEditorWindow
    {
        public static void RepaintAll() => throw new NotImplementedException("compile-check stub");
    }

    public enum MessageType
    {
        None = 0,
        Info = 1,
        Warning = 2,
        Error = 3,
    }

    public enum PivotRotation
    {
        Local = 0,
        Global = 1,
    }

    public sealed class Tools : ScriptableObject
    {
        public static PivotRotation pivotRotation => throw new NotImplementedException("compile-check stub");
    }

    public sealed class EditorStyles
    {
        public static GUIStyle boldLabel => throw new NotImplementedException("compile-check stub");
        public static GUIStyle miniLabel => throw new NotImplementedException("compile-check stub");
        public static GUIStyle helpBox => throw new NotImplementedException("compile-check stub");
        public static GUIStyle wordWrappedMiniLabel => throw new NotImplementedException("compile-check stub");
    }

    public class EditorGUI
    {
        public static void BeginChangeCheck() => throw new NotImplementedException("compile-check stub");
        public static bool EndChangeCheck() => throw new NotImplementedException("compile-check stub");

        public struct DisabledScope : IDisposable
        {
            public DisabledScope(bool disabled) => throw new NotImplementedException("compile-check stub");
            public void Dispose() => throw new NotImplementedException("compile-check stub");
        }

        public class IndentLevelScope : GUI.Scope
        {
            public IndentLevelScope() => throw new NotImplementedException("compile-check stub");
            public IndentLevelScope(int increment) => throw new NotImplementedException("compile-check stub");
            protected override void CloseScope() => throw new NotImplementedException("compile-check stub");
        }
    }

    public sealed class EditorGUILayout
    {
        public static void LabelField(string label, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        public static void LabelField(string label, GUIStyle style, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        public static void LabelField(GUIContent label, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        public static void LabelField(GUIContent label, GUIStyle style, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        public static void LabelField(string label, string label2, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        public static void LabelField(string label, string label2, GUIStyle style, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        public static void LabelField(GUIContent label, GUIContent label2, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        public static void LabelField(GUIContent label, GUIContent label2, GUIStyle style, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        public static void HelpBox(string message, MessageType type) => throw new NotImplementedException("compile-check stub");
        public static void HelpBox(string message, MessageType type, bool wide) => throw new NotImplementedException("compile-check stub");
        public static void HelpBox(GUIContent content, bool wide = true) => throw new NotImplementedException("compile-check stub");
        public static bool Toggle(bool value, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        public static bool Toggle(string label, bool value, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        public static bool Toggle(GUIContent label, bool value, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        public static bool Toggle(bool value, GUIStyle style, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        public static bool Toggle(string label, bool value, GUIStyle style, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        public static bool Toggle(GUIContent label, bool value, GUIStyle style, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        public static bool ToggleLeft(string label, bool value, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        public static bool ToggleLeft(GUIContent label, bool value, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        public static bool ToggleLeft(string label, bool value, GUIStyle labelStyle, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        public static bool ToggleLeft(GUIContent label, bool value, GUIStyle labelStyle, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        public static float Slider(float value, float leftValue, float rightValue, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        public static float Slider(string label, float value, float leftValue, float rightValue, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        public static float Slider(GUIContent label, float value, float leftValue, float rightValue, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        public static void Slider(SerializedProperty property, float leftValue, float rightValue, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        public static void Slider(SerializedProperty property, float leftValue, float rightValue, string label, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        public static void Slider(SerializedProperty property, float leftValue, float rightValue, GUIContent label, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        [Obsolete("obsolete in Unity 2022.3: pass allowSceneObjects")]
        public static Object ObjectField(Object? obj, Type objType, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        public static Object ObjectField(Object? obj, Type objType, Object targetBeingEdited, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        public static Object ObjectField(Object? obj, Type objType, bool allowSceneObjects, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        [Obsolete("obsolete in Unity 2022.3: pass allowSceneObjects")]
        public static Object ObjectField(string label, Object? obj, Type objType, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        public static Object ObjectField(string label, Object? obj, Type objType, Object targetBeingEdited, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        public static Object ObjectField(string label, Object? obj, Type objType, bool allowSceneObjects, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        [Obsolete("obsolete in Unity 2022.3: pass allowSceneObjects")]
        public static Object ObjectField(GUIContent label, Object? obj, Type objType, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        public static Object ObjectField(GUIContent label, Object? obj, Type objType, Object targetBeingEdited, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        public static Object ObjectField(GUIContent label, Object? obj, Type objType, bool allowSceneObjects, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        public static void ObjectField(SerializedProperty property, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        public static void ObjectField(SerializedProperty property, GUIContent label, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        public static void ObjectField(SerializedProperty property, Type objType, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        public static void ObjectField(SerializedProperty property, Type objType, GUIContent label, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        public static string DelayedTextField(string text, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        public static string DelayedTextField(string text, GUIStyle style, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        public static string DelayedTextField(string label, string text, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        public static string DelayedTextField(string label, string text, GUIStyle style, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        public static string DelayedTextField(GUIContent label, string text, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        public static string DelayedTextField(GUIContent label, string text, GUIStyle style, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        public static void DelayedTextField(SerializedProperty property, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        public static void DelayedTextField(SerializedProperty property, GUIContent label, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        public static string PasswordField(string password, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        public static string PasswordField(string password, GUIStyle style, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        public static string PasswordField(string label, string password, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        public static string PasswordField(string label, string password, GUIStyle style, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        public static string PasswordField(GUIContent label, string password, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        public static string PasswordField(GUIContent label, string password, GUIStyle style, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        public static bool PropertyField(SerializedProperty property, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        public static bool PropertyField(SerializedProperty property, GUIContent label, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        public static bool PropertyField(SerializedProperty property, bool includeChildren, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        public static bool PropertyField(SerializedProperty property, GUIContent label, bool includeChildren, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        public static void SelectableLabel(string text, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        public static void SelectableLabel(string text, GUIStyle style, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        public static Vector2 BeginScrollView(Vector2 scrollPosition, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        public static Vector2 BeginScrollView(Vector2 scrollPosition, bool alwaysShowHorizontal, bool alwaysShowVertical, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        public static Vector2 BeginScrollView(Vector2 scrollPosition, GUIStyle horizontalScrollbar, GUIStyle verticalScrollbar, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        public static Vector2 BeginScrollView(Vector2 scrollPosition, GUIStyle style, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        public static Vector2 BeginScrollView(Vector2 scrollPosition, bool alwaysShowHorizontal, bool alwaysShowVertical, GUIStyle horizontalScrollbar, GUIStyle verticalScrollbar, GUIStyle background, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        public static void EndScrollView() => throw new NotImplementedException("compile-check stub");
        public static void Space() => throw new NotImplementedException("compile-check stub");
        public static void Space(float width) => throw new NotImplementedException("compile-check stub");
        public static void Space(float width, bool expand) => throw new NotImplementedException("compile-check stub");

        public class HorizontalScope : GUI.Scope
        {
            public HorizontalScope(params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
            public HorizontalScope(GUIStyle style, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
            protected override void CloseScope() => throw new NotImplementedException("compile-check stub");
        }
    }

    public sealed class Handles
    {
        public static Color color { get => throw new NotImplementedException("compile-check stub"); set => throw new NotImplementedException("compile-check stub"); }
        public static Vector3 PositionHandle(Vector3 position, Quaternion rotation) => throw new NotImplementedException("compile-check stub");
        public static Vector3 PositionHandle(PositionHandleIds ids, Vector3 position, Quaternion rotation) => throw new NotImplementedException("compile-check stub");
        public static Quaternion RotationHandle(Quaternion rotation, Vector3 position) => throw new NotImplementedException("compile-check stub");
        public static Quaternion RotationHandle(RotationHandleIds ids, Quaternion rotation, Vector3 position) => throw new NotImplementedException("compile-check stub");
        public static void DotHandleCap(int controlID, Vector3 position, Quaternion rotation, float size, EventType eventType) => throw new NotImplementedException("compile-check stub");
        public static void DrawDottedLine(Vector3 p1, Vector3 p2, float screenSpaceSize) => throw new NotImplementedException("compile-check stub");
        public static void BeginGUI() => throw new NotImplementedException("compile-check stub");
        public static void BeginGUI(Rect position) => throw new NotImplementedException("compile-check stub");
        public static void EndGUI() => throw new NotImplementedException("compile-check stub");

        public struct PositionHandleIds
        {
        }

        public struct RotationHandleIds
        {
        }
    }

    public sealed class HandleUtility
    {
        public static int nearestControl => throw new NotImplementedException("compile-check stub");
        public static float GetHandleSize(Vector3 position) => throw new NotImplementedException("compile-check stub");
        public static void AddControl(int controlId, float distance) => throw new NotImplementedException("compile-check stub");
        public static float DistanceToCircle(Vector3 position, float radius) => throw new NotImplementedException("compile-check stub");
        public static float DistanceToCircle(CameraProjectionCache projection, Vector3 position, float radius) => throw new NotImplementedException("compile-check stub");
    }

    public class Undo
    {
        public delegate void UndoRedoCallback();
        public static UndoRedoCallback? undoRedoPerformed;
        public static void RecordObject(Object objectToUndo, string name) => throw new NotImplementedException("compile-check stub");
        public static void RecordObjects(Object[] objectsToUndo, string name) => throw new NotImplementedException("compile-check stub");
        public static void IncrementCurrentGroup() => throw new NotImplementedException("compile-check stub");
        public static int GetCurrentGroup() => throw new NotImplementedException("compile-check stub");
        public static void SetCurrentGroupName(string name) => throw new NotImplementedException("compile-check stub");
        public static void CollapseUndoOperations(int groupIndex) => throw new NotImplementedException("compile-check stub");
        public static void PerformUndo() => throw new NotImplementedException("compile-check stub");
    }

    public sealed class Selection
    {
        // Null when nothing is selected; setting null clears the selection.
        public static GameObject? activeGameObject { get => throw new NotImplementedException("compile-check stub"); set => throw new NotImplementedException("compile-check stub"); }
        public static Object? activeObject { get => throw new NotImplementedException("compile-check stub"); set => throw new NotImplementedException("compile-check stub"); }
    }

    public sealed class PrefabUtility
    {
        public static void RecordPrefabInstancePropertyModifications(Object targetObject) => throw new NotImplementedException("compile-check stub");
    }

    public enum PlayModeStateChange
    {
        EnteredEditMode = 0,
        ExitingEditMode = 1,
        EnteredPlayMode = 2,
        ExitingPlayMode = 3,
    }

    public sealed class EditorApplication
    {
        public delegate void CallbackFunction();
        public static CallbackFunction? update;
        public static CallbackFunction? delayCall;
        public static bool isPlaying => throw new NotImplementedException("compile-check stub");
        public static event Action<PlayModeStateChange> playModeStateChanged;
        public static event Action quitting;
    }

    public static class AssemblyReloadEvents
    {
        public delegate void AssemblyReloadCallback();
        public static event AssemblyReloadCallback beforeAssemblyReload;
    }

    [AttributeUsage(AttributeTargets.Class)]
    public class InitializeOnLoadAttribute : Attribute
    {
    }

    public enum SettingsScope
    {
        User = 0,
        Project = 1,
    }

    public class SettingsProvider
    {
        public SettingsProvider(string path, SettingsScope scopes, IEnumerable<string>? keywords = null) => throw new NotImplementedException("compile-check stub");
        public virtual void OnActivate(string searchContext, VisualElement rootElement) => throw new NotImplementedException("compile-check stub");
        public virtual void OnDeactivate() => throw new NotImplementedException("compile-check stub");
        public virtual void OnGUI(string searchContext) => throw new NotImplementedException("compile-check stub");
        public void Repaint() => throw new NotImplementedException("compile-check stub");
    }

    [AttributeUsage(AttributeTargets.Method)]
    public sealed class SettingsProviderAttribute : Attribute
    {
    }

    public sealed class EditorPrefs
    {
        public static string GetString(string key) => throw new NotImplementedException("compile-check stub");
        public static string GetString(string key, string defaultValue) => throw new NotImplementedException("compile-check stub");
        public static void SetString(string key, string value) => throw new NotImplementedException("compile-check stub");
        public static void DeleteKey(string key) => throw new NotImplementedException("compile-check stub");
    }

    public sealed class SessionState
    {
        public static bool GetBool(string key, bool defaultValue) => throw new NotImplementedException("compile-check stub");
        public static void SetBool(string key, bool value) => throw new NotImplementedException("compile-check stub");
        public static void EraseBool(string key) => throw new NotImplementedException("compile-check stub");
    }

    public class ScriptableSingleton<T> : ScriptableObject where T : ScriptableObject
    {
        public static T instance => throw new NotImplementedException("compile-check stub");
        protected virtual void Save(bool saveAsText) => throw new NotImplementedException("compile-check stub");
    }

    [AttributeUsage(AttributeTargets.Class)]
    public class FilePathAttribute : Attribute
    {
        public enum Location
        {
            PreferencesFolder = 0,
            ProjectFolder = 1,
        }

        public FilePathAttribute(string relativePath, Location location) => throw new NotImplementedException("compile-check stub");
    }
}

namespace UnityEditor.EditorTools
{
    public static class ToolManager
    {
        // Null when no tool is active.
        public static Type? activeToolType => throw new NotImplementedException("compile-check stub");
        public static void SetActiveTool<T>() where T : EditorTool => throw new NotImplementedException("compile-check stub");
        public static void SetActiveTool(Type type) => throw new NotImplementedException("compile-check stub");
        public static void SetActiveTool(EditorTool tool) => throw new NotImplementedException("compile-check stub");
    }

    public abstract class EditorTool : ScriptableObject
    {
        public Object target => throw new NotImplementedException("compile-check stub");
        public virtual GUIContent toolbarIcon => throw new NotImplementedException("compile-check stub");
        public virtual void OnActivated() => throw new NotImplementedException("compile-check stub");
        public virtual void OnWillBeDeactivated() => throw new NotImplementedException("compile-check stub");
        public virtual void OnToolGUI(EditorWindow window) => throw new NotImplementedException("compile-check stub");
    }

    [AttributeUsage(AttributeTargets.Class)]
    public sealed class EditorToolAttribute : Attribute
    {
        public EditorToolAttribute(string displayName, Type? componentToolTarget = null) => throw new NotImplementedException("compile-check stub");
        public EditorToolAttribute(string displayName, Type? componentToolTarget, Type? editorToolContext) => throw new NotImplementedException("compile-check stub");
    }
}
