using System;
using System.Collections.Generic;
using System.Linq;
using System.Reflection;
using ProtoRes.Posing.Client;
using Xunit;

namespace ProtoRes.Posing.Tests.PublicApi
{
    /// <summary>
    /// The core's public and protected surface speaks in domain types (<see cref="PoseEffector"/>,
    /// <see cref="SolveSettings"/>, <see cref="PoseServerInfo"/>, <see cref="ProtoRes.Posing.Kinematics.SolvedPose"/>, ...), not
    /// in the generated <c>Protores.V1</c> messages, so the wire can change without breaking
    /// callers and a caller cannot build a message the client never checked.
    /// </summary>
    public class WireTypesOutOfPublicApiTests
    {
        private const string WireNamespace = "Protores.V1";

        [Fact]
        public void NoPublicOrProtectedMemberOutsideTheWireNamespaceMentionsAWireType()
        {
            var found = WireMentions(typeof(PoseClient).Assembly);
            Assert.True(found.Count == 0,
                "these public members expose generated Protores.V1 types; use the domain types instead:\n  "
                + string.Join("\n  ", found.Distinct()));
        }

        [Fact]
        public void TheWalkFindsWireTypesInEveryKindOfMember()
        {
            // The walk itself must be able to fail: a type that shows wire types everywhere.
            var found = WireMentions(typeof(WireTypesOutOfPublicApiTests).Assembly)
                .Where(m => m.StartsWith(typeof(LeakyExample).FullName!, StringComparison.Ordinal)).ToList();
            string[] expected =
            {
                "ProtoRes.Posing.Tests.PublicApi.LeakyExample (base or interface System.Collections.Generic.IEnumerable`1[Protores.V1.Effector])",
                "ProtoRes.Posing.Tests.PublicApi.LeakyExample..ctor(...) (parameter options: Protores.V1.SolveOptions)",
                "ProtoRes.Posing.Tests.PublicApi.LeakyExample.Field (field type Protores.V1.Vec3)",
                "ProtoRes.Posing.Tests.PublicApi.LeakyExample.Property (property type Protores.V1.Effector[])",
                "ProtoRes.Posing.Tests.PublicApi.LeakyExample.Changed (event type System.Action`1[Protores.V1.SolveResponse])",
                "ProtoRes.Posing.Tests.PublicApi.LeakyExample.Make(...) (return System.Collections.Generic.List`1[Protores.V1.Effector])",
                "ProtoRes.Posing.Tests.PublicApi.LeakyExample.GetEnumerator(...) (return System.Collections.Generic.IEnumerator`1[Protores.V1.Effector])",
                "ProtoRes.Posing.Tests.PublicApi.LeakyExample.Protected(...) (parameter response: Protores.V1.SolveResponse&)",
                "ProtoRes.Posing.Tests.PublicApi.LeakyExample.Generic(...) (generic constraint of T: Google.Protobuf.IMessage`1[Protores.V1.Skeleton])",
            };
            Assert.Equal(expected.OrderBy(s => s, StringComparer.Ordinal), found.OrderBy(s => s, StringComparer.Ordinal));
        }

        internal static List<string> WireMentions(Assembly assembly)
        {
            var found = new List<string>();
            foreach (var type in assembly.GetExportedTypes())
            {
                if (type.Namespace == WireNamespace)
                    continue;
                var name = type.FullName!.Replace('+', '.');
                var bases = new List<Type>(type.GetInterfaces());
                if (type.BaseType != null)
                    bases.Add(type.BaseType);
                foreach (var b in bases.Where(Mentions))
                    found.Add($"{name} (base or interface {b})");
                const BindingFlags all = BindingFlags.Public | BindingFlags.NonPublic | BindingFlags.Instance
                    | BindingFlags.Static | BindingFlags.DeclaredOnly;
                foreach (var member in type.GetMembers(all))
                {
                    switch (member)
                    {
                        case FieldInfo field when Visible(field.IsPublic, field.IsFamily, field.IsFamilyOrAssembly):
                            if (Mentions(field.FieldType))
                                found.Add($"{name}.{field.Name} (field type {field.FieldType})");
                            break;
                        case PropertyInfo property when property.GetAccessors(true).Any(a => Visible(a.IsPublic, a.IsFamily, a.IsFamilyOrAssembly)):
                            if (Mentions(property.PropertyType))
                                found.Add($"{name}.{property.Name} (property type {property.PropertyType})");
                            foreach (var index in property.GetIndexParameters().Where(p => Mentions(p.ParameterType)))
                                found.Add($"{name}.{property.Name} (index {index.Name}: {index.ParameterType})");
                            break;
                        case EventInfo e when e.AddMethod != null && Visible(e.AddMethod.IsPublic, e.AddMethod.IsFamily, e.AddMethod.IsFamilyOrAssembly):
                            if (Mentions(e.EventHandlerType!))
                                found.Add($"{name}.{e.Name} (event type {e.EventHandlerType})");
                            break;
                        case MethodBase method when Visible(method.IsPublic, method.IsFamily, method.IsFamilyOrAssembly)
                                                     && !IsAccessor(method):
                            var where = $"{name}.{method.Name}(...)";
                            if (method is MethodInfo info && Mentions(info.ReturnType))
                                found.Add($"{where} (return {info.ReturnType})");
                            foreach (var parameter in method.GetParameters().Where(p => Mentions(p.ParameterType)))
                                found.Add($"{where} (parameter {parameter.Name}: {parameter.ParameterType})");
                            if (method.IsGenericMethodDefinition)
                                foreach (var argument in method.GetGenericArguments())
                                    foreach (var constraint in argument.GetGenericParameterConstraints().Where(Mentions))
                                        found.Add($"{where} (generic constraint of {argument.Name}: {constraint})");
                            break;
                    }
                }
                if (type.IsGenericTypeDefinition)
                    foreach (var argument in type.GetGenericArguments())
                        foreach (var constraint in argument.GetGenericParameterConstraints().Where(Mentions))
                            found.Add($"{name} (generic constraint of {argument.Name}: {constraint})");
            }
            return found;
        }

        private static bool Visible(bool isPublic, bool isFamily, bool isFamilyOrAssembly) =>
            isPublic || isFamily || isFamilyOrAssembly;

        // Property and event accessors are reported as their property or event.
        private static bool IsAccessor(MethodBase method) =>
            method.IsSpecialName && (method.Name.StartsWith("get_", StringComparison.Ordinal)
                                     || method.Name.StartsWith("set_", StringComparison.Ordinal)
                                     || method.Name.StartsWith("add_", StringComparison.Ordinal)
                                     || method.Name.StartsWith("remove_", StringComparison.Ordinal));

        // The type, or any type it is built from (array element, by-ref target, generic argument).
        private static bool Mentions(Type type)
        {
            if (type.HasElementType)
                return Mentions(type.GetElementType()!);
            if (type.IsGenericParameter)
                return false;
            if (type.Namespace == WireNamespace)
                return true;
            return type.IsGenericType && type.GetGenericArguments().Any(Mentions);
        }
    }

    /// <summary>A type that shows wire types in every kind of member, to prove the walk finds them.</summary>
    public class LeakyExample : IEnumerable<Protores.V1.Effector>
    {
        /// <summary>A field.</summary>
        public Protores.V1.Vec3 Field = new Protores.V1.Vec3();

        /// <summary>A constructor.</summary>
        public LeakyExample(Protores.V1.SolveOptions options) => Property = options == null ? null : Array.Empty<Protores.V1.Effector>();

        /// <summary>A property.</summary>
        public Protores.V1.Effector[]? Property { get; }

        /// <summary>An event.</summary>
        public event Action<Protores.V1.SolveResponse>? Changed;

        /// <summary>A return type.</summary>
        public static List<Protores.V1.Effector> Make() => new List<Protores.V1.Effector>();

        /// <summary>A generic constraint.</summary>
        public static void Generic<T>() where T : Google.Protobuf.IMessage<Protores.V1.Skeleton> => Internal();

        /// <summary>An enumerator.</summary>
        public IEnumerator<Protores.V1.Effector> GetEnumerator()
        {
            Changed?.Invoke(new Protores.V1.SolveResponse());
            return Make().GetEnumerator();
        }

        System.Collections.IEnumerator System.Collections.IEnumerable.GetEnumerator() => GetEnumerator();

        /// <summary>A protected by-ref parameter.</summary>
        protected static void Protected(ref Protores.V1.SolveResponse response) => response = new Protores.V1.SolveResponse();

        // Not visible outside the assembly: not reported.
        internal static Protores.V1.Effector Internal() => new Protores.V1.Effector();

        private static Protores.V1.Effector Private() => Internal();
    }
}
