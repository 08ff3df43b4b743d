// Compile check only: declarations written from Unity's public docs and the signatures in its C#
// reference source (2022.3); never shipped; proves nothing about Unity's behaviour.
// Only the members the ProtoRes Unity layer uses, each method with ALL its public overloads
// (so overload resolution and ambiguities match Unity's); every body throws. See ../README.md.
#pragma warning disable CS0067, CS0660, CS0661, CS8618, CS1591
using System;
using System.Diagnostics.CodeAnalysis;

namespace UnityEngine
{
    public class Object
    {
        public string name => throw new NotImplementedException("compile-check stub");
        public static bool operator ==(Object? x, Object? y) => throw new NotImplementedException("compile-check stub");
        public static bool operator !=(Object? x, Object? y) => throw new NotImplementedException("compile-check stub");
        public static implicit operator bool(Object? exists) => throw new NotImplementedException("compile-check stub");
        public static void DestroyImmediate(Object obj, bool allowDestroyingAssets) => throw new NotImplementedException("compile-check stub");
        public static void DestroyImmediate(Object obj) => throw new NotImplementedException("compile-check stub");
    }

    public class Component : Object
    {
        public Transform transform => throw new NotImplementedException("compile-check stub");
        public GameObject gameObject => throw new NotImplementedException("compile-check stub");
        public Component GetComponent(Type type) => throw new NotImplementedException("compile-check stub");
        public T GetComponent<T>() => throw new NotImplementedException("compile-check stub");
        public Component GetComponent(string type) => throw new NotImplementedException("compile-check stub");
    }

    public sealed class GameObject : Object
    {
        public GameObject(string name) => throw new NotImplementedException("compile-check stub");
        public GameObject() => throw new NotImplementedException("compile-check stub");
        public GameObject(string name, params Type[] components) => throw new NotImplementedException("compile-check stub");
        public bool activeInHierarchy => throw new NotImplementedException("compile-check stub");
        public Transform transform => throw new NotImplementedException("compile-check stub");
        public Component AddComponent(Type componentType) => throw new NotImplementedException("compile-check stub");
        public T AddComponent<T>() where T : Component => throw new NotImplementedException("compile-check stub");
    }

    public class Behaviour : Component
    {
        public bool enabled { get => throw new NotImplementedException("compile-check stub"); set => throw new NotImplementedException("compile-check stub"); }
        public bool isActiveAndEnabled => throw new NotImplementedException("compile-check stub");
    }

    public class MonoBehaviour : Behaviour
    {
    }

    public class ScriptableObject : Object
    {
    }

    public class Transform : Component
    {
        public Vector3 position { get => throw new NotImplementedException("compile-check stub"); set => throw new NotImplementedException("compile-check stub"); }
        public Quaternion rotation { get => throw new NotImplementedException("compile-check stub"); set => throw new NotImplementedException("compile-check stub"); }
        public Vector3 localPosition { get => throw new NotImplementedException("compile-check stub"); set => throw new NotImplementedException("compile-check stub"); }
        public Quaternion localRotation { get => throw new NotImplementedException("compile-check stub"); set => throw new NotImplementedException("compile-check stub"); }
        public Vector3 localScale { get => throw new NotImplementedException("compile-check stub"); set => throw new NotImplementedException("compile-check stub"); }
        public Transform parent => throw new NotImplementedException("compile-check stub");
        public void SetParent(Transform p) => throw new NotImplementedException("compile-check stub");
        public void SetParent(Transform parent, bool worldPositionStays) => throw new NotImplementedException("compile-check stub");
        public Vector3 TransformPoint(Vector3 position) => throw new NotImplementedException("compile-check stub");
        public Vector3 TransformPoint(float x, float y, float z) => throw new NotImplementedException("compile-check stub");
        public Vector3 InverseTransformPoint(Vector3 position) => throw new NotImplementedException("compile-check stub");
        public Vector3 InverseTransformPoint(float x, float y, float z) => throw new NotImplementedException("compile-check stub");
    }

    public class Animator : Behaviour
    {
        public Avatar avatar { get => throw new NotImplementedException("compile-check stub"); set => throw new NotImplementedException("compile-check stub"); }
        public Transform GetBoneTransform(HumanBodyBones humanBoneId) => throw new NotImplementedException("compile-check stub");
        public void Rebind() => throw new NotImplementedException("compile-check stub");
    }

    public class Avatar : Object
    {
        public bool isValid => throw new NotImplementedException("compile-check stub");
        public bool isHuman => throw new NotImplementedException("compile-check stub");
        public HumanDescription humanDescription => throw new NotImplementedException("compile-check stub");
    }

    public struct HumanDescription
    {
        public HumanBone[] human;
        public SkeletonBone[] skeleton;
        public float upperArmTwist { get => throw new NotImplementedException("compile-check stub"); set => throw new NotImplementedException("compile-check stub"); }
        public float lowerArmTwist { get => throw new NotImplementedException("compile-check stub"); set => throw new NotImplementedException("compile-check stub"); }
        public float upperLegTwist { get => throw new NotImplementedException("compile-check stub"); set => throw new NotImplementedException("compile-check stub"); }
        public float lowerLegTwist { get => throw new NotImplementedException("compile-check stub"); set => throw new NotImplementedException("compile-check stub"); }
        public float armStretch { get => throw new NotImplementedException("compile-check stub"); set => throw new NotImplementedException("compile-check stub"); }
        public float legStretch { get => throw new NotImplementedException("compile-check stub"); set => throw new NotImplementedException("compile-check stub"); }
        public float feetSpacing { get => throw new NotImplementedException("compile-check stub"); set => throw new NotImplementedException("compile-check stub"); }
        public bool hasTranslationDoF { get => throw new NotImplementedException("compile-check stub"); set => throw new NotImplementedException("compile-check stub"); }
    }

    public struct HumanBone
    {
        public HumanLimit limit;
        public string boneName { get => throw new NotImplementedException("compile-check stub"); set => throw new NotImplementedException("compile-check stub"); }
        public string humanName { get => throw new NotImplementedException("compile-check stub"); set => throw new NotImplementedException("compile-check stub"); }
    }

    public struct HumanLimit
    {
        public bool useDefaultValues { get => throw new NotImplementedException("compile-check stub"); set => throw new NotImplementedException("compile-check stub"); }
        public Vector3 min { get => throw new NotImplementedException("compile-check stub"); set => throw new NotImplementedException("compile-check stub"); }
        public Vector3 max { get => throw new NotImplementedException("compile-check stub"); set => throw new NotImplementedException("compile-check stub"); }
        public Vector3 center { get => throw new NotImplementedException("compile-check stub"); set => throw new NotImplementedException("compile-check stub"); }
        public float axisLength { get => throw new NotImplementedException("compile-check stub"); set => throw new NotImplementedException("compile-check stub"); }
    }

    public class HumanTrait
    {
        public static string[] BoneName => throw new NotImplementedException("compile-check stub");
    }

    public class AvatarBuilder
    {
        public static Avatar BuildHumanAvatar(GameObject go, HumanDescription humanDescription) => throw new NotImplementedException("compile-check stub");
        public static Avatar BuildGenericAvatar(GameObject go, string rootMotionTransformName) => throw new NotImplementedException("compile-check stub");
    }

    public struct SkeletonBone
    {
        public string name;
        public Vector3 position;
        public Quaternion rotation;
        public Vector3 scale;
    }

    public enum HumanBodyBones
    {
        Hips = 0, LeftUpperLeg = 1, RightUpperLeg = 2, LeftLowerLeg = 3, RightLowerLeg = 4, LeftFoot = 5, RightFoot = 6,
        Spine = 7, Chest = 8, Neck = 9, Head = 10, LeftShoulder = 11, RightShoulder = 12, LeftUpperArm = 13, RightUpperArm = 14,
        LeftLowerArm = 15, RightLowerArm = 16, LeftHand = 17, RightHand = 18, LeftToes = 19, RightToes = 20, LeftEye = 21,
        RightEye = 22, Jaw = 23, LeftThumbProximal = 24, LeftThumbIntermediate = 25, LeftThumbDistal = 26,
        LeftIndexProximal = 27, LeftIndexIntermediate = 28, LeftIndexDistal = 29, LeftMiddleProximal = 30,
        LeftMiddleIntermediate = 31, LeftMiddleDistal = 32, LeftRingProximal = 33, LeftRingIntermediate = 34,
        LeftRingDistal = 35, LeftLittleProximal = 36, LeftLittleIntermediate = 37, LeftLittleDistal = 38,
        RightThumbProximal = 39, RightThumbIntermediate = 40, RightThumbDistal = 41, RightIndexProximal = 42,
        RightIndexIntermediate = 43, RightIndexDistal = 44, RightMiddleProximal = 45, RightMiddleIntermediate = 46,
        RightMiddleDistal = 47, RightRingProximal = 48, RightRingIntermediate = 49, RightRingDistal = 50,
        RightLittleProximal = 51, RightLittleIntermediate = 52, RightLittleDistal = 53, UpperChest = 54, LastBone = 55,
    }

    public struct Vector2
    {
        public float x;
        public float y;
    }

    public struct Vector3
    {
        public float x;
        public float y;
        public float z;
        public Vector3(float x, float y, float z) => throw new NotImplementedException("compile-check stub");
        public Vector3(float x, float y) => throw new NotImplementedException("compile-check stub");
        public static Vector3 operator +(Vector3 a, Vector3 b) => throw new NotImplementedException("compile-check stub");
        public static bool operator ==(Vector3 lhs, Vector3 rhs) => throw new NotImplementedException("compile-check stub");
        public static bool operator !=(Vector3 lhs, Vector3 rhs) => throw new NotImplementedException("compile-check stub");
    }

    public struct Quaternion
    {
        public float x;
        public float y;
        public float z;
        public float w;
        public Quaternion(float x, float y, float z, float w) => throw new NotImplementedException("compile-check stub");
        public static Quaternion identity => throw new NotImplementedException("compile-check stub");
        public static Quaternion operator *(Quaternion lhs, Quaternion rhs) => throw new NotImplementedException("compile-check stub");
        public static Vector3 operator *(Quaternion rotation, Vector3 point) => throw new NotImplementedException("compile-check stub");
        public static bool operator ==(Quaternion lhs, Quaternion rhs) => throw new NotImplementedException("compile-check stub");
        public static bool operator !=(Quaternion lhs, Quaternion rhs) => throw new NotImplementedException("compile-check stub");
    }

    public struct Color
    {
        public Color(float r, float g, float b, float a) => throw new NotImplementedException("compile-check stub");
        public Color(float r, float g, float b) => throw new NotImplementedException("compile-check stub");
        public static implicit operator Color(Vector4 v) => throw new NotImplementedException("compile-check stub");
    }

    public struct Rect
    {
        public Rect(float x, float y, float width, float height) => throw new NotImplementedException("compile-check stub");
        public float x { get => throw new NotImplementedException("compile-check stub"); set => throw new NotImplementedException("compile-check stub"); }
        public float y { get => throw new NotImplementedException("compile-check stub"); set => throw new NotImplementedException("compile-check stub"); }
        public float width { get => throw new NotImplementedException("compile-check stub"); set => throw new NotImplementedException("compile-check stub"); }
        public float height { get => throw new NotImplementedException("compile-check stub"); set => throw new NotImplementedException("compile-check stub"); }
        public Rect(Vector2 position, Vector2 size) => throw new NotImplementedException("compile-check stub");
        public Rect(Rect source) => throw new NotImplementedException("compile-check stub");
    }

    public struct Mathf
    {
        public const float PI = 3.14159274F;
        public static float Clamp01(float value) => throw new NotImplementedException("compile-check stub");
        public static float Sin(float f) => throw new NotImplementedException("compile-check stub");
        public static float Cos(float f) => throw new NotImplementedException("compile-check stub");
    }

    public class Debug
    {
        public static void Log(object message) => throw new NotImplementedException("compile-check stub");
        public static void Log(object message, Object context) => throw new NotImplementedException("compile-check stub");
        public static void LogWarning(object message) => throw new NotImplementedException("compile-check stub");
        public static void LogWarning(object message, Object context) => throw new NotImplementedException("compile-check stub");
        public static void LogException(Exception exception) => throw new NotImplementedException("compile-check stub");
        public static void LogException(Exception exception, Object context) => throw new NotImplementedException("compile-check stub");
    }

    public class Time
    {
        public static float time => throw new NotImplementedException("compile-check stub");
    }

    public class Application
    {
        public static bool isPlaying => throw new NotImplementedException("compile-check stub");
        public static bool IsPlaying(Object obj) => throw new NotImplementedException("compile-check stub");
        public static string dataPath => throw new NotImplementedException("compile-check stub");
        public static event Action quitting;
    }

    [AttributeUsage(AttributeTargets.Field)]
    public sealed class SerializeField : Attribute
    {
    }

    [AttributeUsage(AttributeTargets.Field)]
    public class PropertyAttribute : Attribute
    {
    }

    public sealed class TooltipAttribute : PropertyAttribute
    {
        public TooltipAttribute(string tooltip) => throw new NotImplementedException("compile-check stub");
    }

    public sealed class RangeAttribute : PropertyAttribute
    {
        public RangeAttribute(float min, float max) => throw new NotImplementedException("compile-check stub");
    }

    [AttributeUsage(AttributeTargets.Class, AllowMultiple = true)]
    public sealed class RequireComponent : Attribute
    {
        public RequireComponent(Type requiredComponent) => throw new NotImplementedException("compile-check stub");
    }

    [AttributeUsage(AttributeTargets.Class)]
    public sealed class ExecuteAlways : Attribute
    {
    }

    [AttributeUsage(AttributeTargets.Class)]
    public sealed class DisallowMultipleComponent : Attribute
    {
    }

    [AttributeUsage(AttributeTargets.Class)]
    public sealed class AddComponentMenu : Attribute
    {
        public AddComponentMenu(string menuName) => throw new NotImplementedException("compile-check stub");
    }

    [AttributeUsage(AttributeTargets.Method)]
    public sealed class RuntimeInitializeOnLoadMethodAttribute : Attribute
    {
    }
}
