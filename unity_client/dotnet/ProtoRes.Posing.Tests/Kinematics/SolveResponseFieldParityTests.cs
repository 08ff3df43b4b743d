// Field parity: every field of the wire's SolveResponse reaches SolvedPose (the C# client's
// result type). Walks the generated descriptor, so a field added to the proto and dropped by
// SolvedPose.FromMessage fails here.
using System;
using System.Collections;
using System.Collections.Generic;
using System.Linq;
using System.Reflection;
using Google.Protobuf.Reflection;
using ProtoRes.Posing.Kinematics;
using Protores.V1;
using Xunit;

namespace ProtoRes.Posing.Tests.Kinematics
{
    public class SolveResponseFieldParityTests
    {
        // Wire field name -> SolvedPose property, where the name is not the field's PascalCase
        // (generated) name. None differ today; the map stays explicit for the day one does.
        private static readonly Dictionary<string, string> NameMap = new Dictionary<string, string>();

        private static string PropertyFor(FieldDescriptor field) =>
            NameMap.TryGetValue(field.Name, out var name) ? name : field.PropertyName;

        public static IEnumerable<object[]> Fields() =>
            SolveResponse.Descriptor.Fields.InDeclarationOrder().Select(f => new object[] { f.Name });

        [Theory]
        [MemberData(nameof(Fields))]
        public void EveryFieldHasASolvedPoseProperty(string fieldName)
        {
            var field = SolveResponse.Descriptor.FindFieldByName(fieldName);
            var property = typeof(SolvedPose).GetProperty(PropertyFor(field), BindingFlags.Public | BindingFlags.Instance);
            Assert.True(property != null, $"SolveResponse.{fieldName} has no SolvedPose.{PropertyFor(field)}: it is dropped on the way to the client");
        }

        [Fact]
        public void FromMessageCarriesEveryFieldsValue()
        {
            var message = Filled();
            var pose = SolvedPose.FromMessage(message);
            foreach (var field in SolveResponse.Descriptor.Fields.InDeclarationOrder())
            {
                var wire = Flatten(field.Accessor.GetValue(message));
                var property = typeof(SolvedPose).GetProperty(PropertyFor(field))!;
                var got = Flatten(property.GetValue(pose));
                Assert.True(wire.Count > 0, field.Name + " was not filled by the test");
                Assert.True(wire.SequenceEqual(got), $"{field.Name}: wire [{string.Join(", ", wire)}] but SolvedPose [{string.Join(", ", got)}]");
            }
        }

        // A response with every field unlike its default (2 joints).
        private static SolveResponse Filled()
        {
            var message = new SolveResponse();
            foreach (var field in SolveResponse.Descriptor.Fields.InDeclarationOrder())
            {
                switch (field.Name)
                {
                    case "root_position":
                        message.RootPosition.Add(new[] { 0.1f, 0.2f, 0.3f });
                        break;
                    case "local_rotations":
                        message.LocalRotations.Add(new[] { 0f, 0f, 0f, 1f, 0f, 0.6f, 0f, 0.8f });
                        break;
                    case "global_rotations":
                        message.GlobalRotations.Add(new[] { 0f, 0.6f, 0f, 0.8f, 0f, 0f, 0f, 1f });
                        break;
                    case "global_positions":
                        message.GlobalPositions.Add(new[] { 0.1f, 0.2f, 0.3f, 0.4f, 0.5f, 0.6f });
                        break;
                    default:
                        Fill(message, field);
                        break;
                }
            }
            return message;
        }

        private static void Fill(SolveResponse message, FieldDescriptor field)
        {
            if (field.IsRepeated)
            {
                var list = (IList)field.Accessor.GetValue(message);
                switch (field.FieldType)
                {
                    case FieldType.UInt32: list.Add(2u); list.Add(0u); return;
                    case FieldType.Int32: list.Add(2); list.Add(0); return;
                    case FieldType.Float: list.Add(0.25f); return;
                }
            }
            else
            {
                switch (field.FieldType)
                {
                    case FieldType.UInt64: field.Accessor.SetValue(message, 7ul); return;
                    case FieldType.UInt32: field.Accessor.SetValue(message, 7u); return;
                    case FieldType.Int32: field.Accessor.SetValue(message, 7); return;
                    case FieldType.Float: field.Accessor.SetValue(message, 0.25f); return;
                    case FieldType.String: field.Accessor.SetValue(message, "model-x"); return;
                }
            }
            throw new Xunit.Sdk.XunitException($"the test does not know how to fill {field.Name} ({field.FieldType}): teach it");
        }

        // Any value as a flat list of doubles/strings: numbers, vectors, quaternions and lists of them.
        private static List<string> Flatten(object? value)
        {
            var items = new List<string>();
            void Add(object? v)
            {
                switch (v)
                {
                    case null: return;
                    case string s: items.Add(s); return;
                    case System.Numerics.Vector3 p: Add(p.X); Add(p.Y); Add(p.Z); return;
                    case System.Numerics.Quaternion q: Add(q.X); Add(q.Y); Add(q.Z); Add(q.W); return;
                    case IEnumerable e: foreach (var x in e) Add(x); return;
                    default: items.Add(Convert.ToDouble(v).ToString("R")); return;
                }
            }
            Add(value);
            return items;
        }
    }
}
