using System;
using System.Collections.Generic;
using System.IO;
using System.Numerics;
using System.Text.Json;
using ProtoRes.Posing.Client;

namespace ProtoRes.Posing.Tests.Support
{
    /// <summary>
    /// Reads the project's effector JSON (<c>{"effectors": [...]}</c>, as
    /// <c>protores.client.effectors_from_json</c>). Test-only: System.Text.Json is not part of
    /// netstandard2.1, so the core does not parse JSON.
    /// </summary>
    public static class EffectorFile
    {
        /// <summary>The shipped example's effectors (<c>examples/effectors.json</c>).</summary>
        public static List<PoseEffector> Example() => Read(RepositoryPaths.Get("examples", "effectors.json"));

        /// <summary>The effectors of a file.</summary>
        public static List<PoseEffector> Read(string path)
        {
            using var document = JsonDocument.Parse(File.ReadAllText(path));
            var list = new List<PoseEffector>();
            foreach (var entry in document.RootElement.GetProperty("effectors").EnumerateArray())
            {
                var joint = entry.GetProperty("joint");
                var name = joint.ValueKind == JsonValueKind.String ? joint.GetString()! : "#";
                var tolerance = entry.TryGetProperty("tolerance", out var t) ? (float)t.GetDouble() : 0f;
                float? weight = entry.TryGetProperty("weight", out var w) ? (float)w.GetDouble() : (float?)null;
                PoseEffector effector;
                switch (entry.GetProperty("type").GetString())
                {
                    case "position":
                        effector = EffectorFactory.Position(name, Vec(entry.GetProperty("position")), tolerance, weight);
                        break;
                    case "rotation":
                        var q = Floats(entry.GetProperty("rotation"), 4);
                        effector = EffectorFactory.Rotation(name, new Quaternion(q[0], q[1], q[2], q[3]), tolerance, weight);
                        break;
                    case "look_at":
                        effector = EffectorFactory.LookAt(name, Vec(entry.GetProperty("target")), Vec(entry.GetProperty("direction")), tolerance, weight);
                        break;
                    default:
                        throw new FormatException($"{path}: unknown effector type in {entry}");
                }
                list.Add(joint.ValueKind == JsonValueKind.String ? effector : effector.WithJointIndex(joint.GetInt32()));
            }
            return list;
        }

        // Python's float(v) then float32 on the wire: parse as double, then narrow, as it does.
        private static float[] Floats(JsonElement array, int count)
        {
            var values = new float[count];
            var i = 0;
            foreach (var v in array.EnumerateArray())
                values[i++] = (float)v.GetDouble();
            if (i != count)
                throw new FormatException($"expected {count} numbers, got {i}");
            return values;
        }

        private static Vector3 Vec(JsonElement array)
        {
            var v = Floats(array, 3);
            return new Vector3(v[0], v[1], v[2]);
        }
    }
}
