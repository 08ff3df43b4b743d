using System;
using System.Collections.Generic;
using System.IO;
using System.Text.Json;
using Protores.V1;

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
        public static List<Effector> Example() => Read(RepositoryPaths.Get("examples", "effectors.json"));

        /// <summary>A wire vector from a numerics one.</summary>
        public static Vec3 ToMessage(System.Numerics.Vector3 v) => new Vec3 { X = v.X, Y = v.Y, Z = v.Z };

        /// <summary>The effectors of a file.</summary>
        public static List<Effector> Read(string path)
        {
            using var document = JsonDocument.Parse(File.ReadAllText(path));
            var list = new List<Effector>();
            foreach (var entry in document.RootElement.GetProperty("effectors").EnumerateArray())
            {
                var effector = new Effector();
                var joint = entry.GetProperty("joint");
                if (joint.ValueKind == JsonValueKind.String)
                    effector.JointName = joint.GetString();
                else
                    effector.JointIndex = joint.GetUInt32();
                switch (entry.GetProperty("type").GetString())
                {
                    case "position":
                        effector.Type = EffectorType.Position;
                        effector.TargetPosition = Vec(entry.GetProperty("position"));
                        break;
                    case "rotation":
                        var q = Floats(entry.GetProperty("rotation"), 4);
                        effector.Type = EffectorType.Rotation;
                        effector.Rotation = new Quaternion { X = q[0], Y = q[1], Z = q[2], W = q[3] };
                        break;
                    case "look_at":
                        effector.Type = EffectorType.LookAt;
                        effector.TargetPosition = Vec(entry.GetProperty("target"));
                        effector.LookAtDirection = Vec(entry.GetProperty("direction"));
                        break;
                    default:
                        throw new FormatException($"{path}: unknown effector type in {entry}");
                }
                if (entry.TryGetProperty("tolerance", out var tolerance))
                    effector.Tolerance = (float)tolerance.GetDouble();
                if (entry.TryGetProperty("weight", out var weight))
                    effector.Weight = (float)weight.GetDouble();
                list.Add(effector);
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

        private static Vec3 Vec(JsonElement array)
        {
            var v = Floats(array, 3);
            return new Vec3 { X = v[0], Y = v[1], Z = v[2] };
        }
    }
}
