// Compile check only: declarations written from Unity's public docs; never shipped; proves nothing about Unity's real signatures or behaviour.
// (Only the members the ProtoRes Unity layer uses; every body throws.)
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
        public static int GetControlID(FocusType focus) => throw new NotImplementedException("compile-check stub");
    }

    public class GUIContent
    {
        public GUIContent(string text, string tooltip) => throw new NotImplementedException("compile-check stub");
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
        public static bool Button(string text, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        public static bool Button(GUIContent content, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        public static void Label(string text, GUIStyle style, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
        public static void BeginArea(Rect screenRect) => throw new NotImplementedException("compile-check stub");
        public static void EndArea() => throw new NotImplementedException("compile-check stub");
        public static GUILayoutOption Width(float width) => throw new NotImplementedException("compile-check stub");
        public static GUILayoutOption Height(float height) => throw new NotImplementedException("compile-check stub");
        public static GUILayoutOption ExpandHeight(bool expand) => throw new NotImplementedException("compile-check stub");

        public class VerticalScope : GUI.Scope
        {
            public VerticalScope(GUIStyle style, params GUILayoutOption[] options) => throw new NotImplementedException("compile-check stub");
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
