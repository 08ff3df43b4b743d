using System;
using System.Collections.Generic;
using System.IO;
using System.Numerics;
using System.Text.Json;
using ProtoRes.Posing.Client;
using Quaternion = System.Numerics.Quaternion;

namespace ProtoRes.Posing.Headless
{
    /// <summary>
    /// Reads the effector JSON that `protores solve` reads (examples/effectors.json, the
    /// README's "Effector JSON"), with the same fields and the same kind of messages:
    /// <c>{"effectors": [{"joint": "lHand" | 10, "type": "position" | "rotation" | "look_at",
    /// "position" | "rotation" | "target" + "direction", "tolerance", "weight"}]}</c>.
    /// Values are in the server's frame; other top-level keys (e.g. "comment") are ignored.
    /// </summary>
    internal static class EffectorFile
    {
        private static readonly HashSet<string> Known = new HashSet<string>(StringComparer.Ordinal)
        {
            "joint", "type", "position", "rotation", "target", "direction", "tolerance", "weight",
        };

        public static List<PoseEffector> Read(string path)
        {
            string text;
            try
            {
                text = File.ReadAllText(path);
            }
            catch (IOException error)
            {
                throw new EffectorFileException($"{path}: {error.Message}");
            }
            catch (UnauthorizedAccessException error)
            {
                throw new EffectorFileException($"{path}: {error.Message}");
            }
            try
            {
                using var document = JsonDocument.Parse(text);
                return Parse(document.RootElement, path);
            }
            catch (JsonException error)
            {
                throw new EffectorFileException($"{path}: not valid JSON ({error.Message})");
            }
        }

        public static List<PoseEffector> Parse(JsonElement root, string where)
        {
            if (root.ValueKind != JsonValueKind.Object || !root.TryGetProperty("effectors", out var list) ||
                list.ValueKind != JsonValueKind.Array)
                throw new EffectorFileException($"{where}: expected an object with an 'effectors' list");
            var effectors = new List<PoseEffector>();
            var index = 0;
            foreach (var entry in list.EnumerateArray())
                effectors.Add(ParseOne(entry, $"{where}: effectors[{index++}]"));
            return effectors;
        }

        private static PoseEffector ParseOne(JsonElement entry, string where)
        {
            if (entry.ValueKind != JsonValueKind.Object)
                throw new EffectorFileException($"{where}: expected an object, got {entry.ValueKind}");
            foreach (var property in entry.EnumerateObject())
                if (!Known.Contains(property.Name))
                    throw new EffectorFileException($"{where}: unknown field '{property.Name}'");
            if (!entry.TryGetProperty("joint", out var joint))
                throw new EffectorFileException($"{where}.joint: missing (a joint name or index)");
            var tolerance = (float)OptionalNumber(entry, "tolerance", where, 0.0);
            float? weight = entry.TryGetProperty("weight", out _) ? (float)OptionalNumber(entry, "weight", where, 1.0) : (float?)null;
            var kind = entry.TryGetProperty("type", out var type) && type.ValueKind == JsonValueKind.String ? type.GetString() : null;
            // The factory takes a joint name; an index replaces the placeholder name afterwards.
            var name = joint.ValueKind == JsonValueKind.String ? joint.GetString() ?? "" : "#";
            uint jointIndex = 0;
            if (!(joint.ValueKind == JsonValueKind.Number && joint.TryGetUInt32(out jointIndex))
                && (joint.ValueKind != JsonValueKind.String || string.IsNullOrEmpty(name)))
                throw new EffectorFileException($"{where}.joint: expected a joint name or index, got {joint}");
            if (jointIndex > int.MaxValue)
                throw new EffectorFileException($"{where}.joint: index {jointIndex} is out of range");
            try
            {
                PoseEffector effector;
                switch (kind)
                {
                    case "position":
                        effector = EffectorFactory.Position(name, Vector(entry, "position", where, kind), tolerance, weight);
                        break;
                    case "rotation":
                        var q = Numbers(entry, "rotation", 4, where, kind);
                        effector = EffectorFactory.Rotation(name, new Quaternion(q[0], q[1], q[2], q[3]), tolerance, weight);
                        break;
                    case "look_at":
                        effector = EffectorFactory.LookAt(name, Vector(entry, "target", where, kind),
                            Vector(entry, "direction", where, kind), tolerance, weight);
                        break;
                    default:
                        throw new EffectorFileException($"{where}.type: expected 'position', 'rotation' or 'look_at', got {type}");
                }
                return joint.ValueKind == JsonValueKind.Number ? effector.WithJointIndex((int)jointIndex) : effector;
            }
            catch (ArgumentException error)
            {
                // The factory names its parameter; the file's field is what the user can fix.
                var message = error.ParamName == null ? error.Message : error.Message.Replace($" (Parameter '{error.ParamName}')", "");
                throw new EffectorFileException($"{where}.{FieldOf(error.ParamName, kind)}: {message}");
            }
        }

        private static string FieldOf(string? parameter, string? kind) => parameter switch
        {
            "target" => kind == "look_at" ? "target" : "position",
            "localDirection" => "direction",
            null => "?",
            _ => parameter,
        };

        private static double OptionalNumber(JsonElement entry, string field, string where, double fallback)
        {
            if (!entry.TryGetProperty(field, out var value))
                return fallback;
            if (value.ValueKind != JsonValueKind.Number)
                throw new EffectorFileException($"{where}.{field}: expected a number, got {value}");
            return value.GetDouble();
        }

        private static Vector3 Vector(JsonElement entry, string field, string where, string kind)
        {
            var v = Numbers(entry, field, 3, where, kind);
            return new Vector3(v[0], v[1], v[2]);
        }

        private static float[] Numbers(JsonElement entry, string field, int size, string where, string kind)
        {
            if (!entry.TryGetProperty(field, out var value))
                throw new EffectorFileException($"{where}.{field}: missing (required for type '{kind}')");
            if (value.ValueKind != JsonValueKind.Array || value.GetArrayLength() != size)
                throw new EffectorFileException($"{where}.{field}: expected {size} numbers, got {value}");
            var numbers = new float[size];
            var i = 0;
            foreach (var item in value.EnumerateArray())
            {
                if (item.ValueKind != JsonValueKind.Number)
                    throw new EffectorFileException($"{where}.{field}: expected {size} numbers, got {value}");
                numbers[i++] = (float)item.GetDouble();
            }
            return numbers;
        }
    }
}
