// Compile check only: declarations written from Unity's public docs and the signatures in its C#
// reference source (2022.3); never shipped; proves nothing about Unity's behaviour.
// Only the members the ProtoRes Unity layer uses, each method with ALL its public overloads
// (so overload resolution and ambiguities match Unity's); every body throws. See ../README.md.
#pragma warning disable CS0067, CS0660, CS0661, CS8618, CS1591
using System;

namespace UnityEngine
{
    public enum FocusType
    {
        Keyboard = 0,
        Passive = 2,
    }

    public enum EventType
    {
        MouseDown = 0,
        MouseUp = 1,
        MouseMove = 2,
        MouseDrag = 3,
        KeyDown = 4,
        KeyUp = 5,
        ScrollWheel = 6,
        Repaint = 7,
        Layout = 8,
    }

    public sealed class Event
    {
        public static Event current => throw new NotImplementedException("compile-check stub");
        public EventType rawType => throw new NotImplementedException("compile-check stub");
        public EventType type { get => throw new NotImplementedException("compile-check stub"); set => throw new NotImplementedException("compile-check stub"); }
        public Vector2 mousePosition { get => throw new NotImplementedException("compile-check stub"); set => throw new NotImplementedException("compile-check stub"); }
        public int button => throw new NotImplementedException("compile-check stub");
        public bool alt => throw new NotImplementedException("compile-check stub");
        public EventType GetTypeForControl(int controlID) => throw new NotImplementedException("compile-check stub");
        public void Use() => throw new NotImplementedException("compile-check stub");
    }

    public class GUIUtility
    {
        public static int hotControl => throw new NotImplementedException("compile-check stub");
        public static int GetControlID(int hint, FocusType focusType, Rect rect) => throw new NotImplementedException("compile-check stub");
        public static int GetControlID(FocusType focus) => throw new NotImplementedException("compile-check stub");
        public static int GetControlID(GUIContent contents, FocusType focus) => throw new NotImplementedException("compile-check stub");
        public static int GetControlID(FocusType focus, Rect position) => throw new NotImplementedException("compile-check stub");
        public static int GetControlID(GUIContent contents, FocusType focus, Rect position) => throw new NotImplementedException("compile-check stub");
        public static int GetControlID(int hint, FocusType focus) => throw new NotImplementedException("compile-check stub");
    }

    public class GUIContent
    {
        public GUIContent() => throw new NotImplementedException("compile-check stub");
        public GUIContent(string text) => throw new NotImplementedException("compile-check stub");
        public GUIContent(Texture image) => throw new NotImplementedException("compile-check stub");
        public GUIContent(string text, Texture image) => throw new NotImplementedException("compile-check stub");
        public GUIContent(string text, string tooltip) => throw new NotImplementedException("compile-check stub");
        public GUIContent(Texture image, string tooltip) => throw new NotImplementedException("compile-check stub");
        public GUIContent(string text, Texture image, string tooltip) => throw new NotImplementedException("compile-check stub");
        public GUIContent(GUIContent src) => throw new NotImplementedException("compile-check stub");
    }

    public sealed class GUIStyle
    {
    }

    public sealed class GUILayoutOption
    {
    }

    public class GUI
    {
        public abstract class Scope : IDisposable
        {
            protected abstract void CloseScope();
            public void Dispose() => throw new NotImplementedException("compile-check stub");
        }
    }

    public class GUILayoutUtility
    {
        public static Rect GetLastRect() => throw new NotImplementedException("compile-check stub");
    }

    public class GUILayout
    {
        public static bool Button(Texture image, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        public static bool Button(string text, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        public static bool Button(GUIContent content, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        public static bool Button(Texture image, GUIStyle style, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        public static bool Button(string text, GUIStyle style, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        public static bool Button(GUIContent content, GUIStyle style, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        public static void Label(Texture image, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        public static void Label(string text, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        public static void Label(GUIContent content, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        public static void Label(Texture image, GUIStyle style, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        public static void Label(string text, GUIStyle style, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        public static void Label(GUIContent content, GUIStyle style, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        public static void BeginArea(Rect screenRect) => throw new NotImplementedException("compile-check stub");
        public static void BeginArea(Rect screenRect, string text) => throw new NotImplementedException("compile-check stub");
        public static void BeginArea(Rect screenRect, Texture image) => throw new NotImplementedException("compile-check stub");
        public static void BeginArea(Rect screenRect, GUIContent content) => throw new NotImplementedException("compile-check stub");
        public static void BeginArea(Rect screenRect, GUIStyle style) => throw new NotImplementedException("compile-check stub");
        public static void BeginArea(Rect screenRect, string text, GUIStyle style) => throw new NotImplementedException("compile-check stub");
        public static void BeginArea(Rect screenRect, Texture image, GUIStyle style) => throw new NotImplementedException("compile-check stub");
        public static void BeginArea(Rect screenRect, GUIContent content, GUIStyle style) => throw new NotImplementedException("compile-check stub");
        public static void EndArea() => throw new NotImplementedException("compile-check stub");
        public static GUILayoutOption Width(float width) => throw new NotImplementedException("compile-check stub");
        public static GUILayoutOption Height(float height) => throw new NotImplementedException("compile-check stub");
        public static GUILayoutOption ExpandHeight(bool expand) => throw new NotImplementedException("compile-check stub");

        public class VerticalScope : GUI.Scope
        {
            public VerticalScope(params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
            public VerticalScope(GUIStyle style, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
            public VerticalScope(string text, GUIStyle style, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
            public VerticalScope(Texture image, GUIStyle style, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
            public VerticalScope(GUIContent content, GUIStyle style, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
            protected override void CloseScope() => throw new NotImplementedException("compile-check stub");
        }
    }
}

namespace UnityEngine.UIElements
{
    public class VisualElement
    {
    }
}
