using System;
using System.Collections.Generic;
using System.IO;
using System.Numerics;
using System.Runtime.CompilerServices;
using System.Text.Json;

namespace ProtoRes.Posing.Tests.Support
{
    /// <summary>Reads <c>examples/effectors.json</c>-style files into wire effectors (server frame).</summary>
    public static class EffectorFile
    {
        /// <summary>The repository root, found from this source file's location.</summary>
        public static string RepositoryRoot([CallerFilePath] string here = "")
        {
            for (var directory = Path.GetDirectoryName(here); directory != null; directory = Path.GetDirectoryName(directory))
                if (File.Exists(Path.Combine(directory, "examples", "effectors.json")))
                    return directory;
            throw new InvalidOperationException("could not find the repository root above " + here);
        }

        /// <summary>The shipped example's effectors.</summary>
        public static List<Protores.V1.Effector> Example() =>
            Read(Path.Combine(RepositoryRoot(), "examples", "effectors.json"));

        /// <summary>Parses a file: {"effectors": [{"joint", "type", "position"|"target"|"rotation"|"direction", "tolerance", "weight"}]}.</summary>
        public static List<Protores.V1.Effector> Read(string path)
        {
            using var document = JsonDocument.Parse(File.ReadAllText(path));
            var result = new List<Protores.V1.Effector>();
            foreach (var entry in document.RootElement.GetProperty("effectors").EnumerateArray())
            {
                var effector = new Protores.V1.Effector { JointName = entry.GetProperty("joint").GetString() };
                switch (entry.GetProperty("type").GetString())
                {
                    case "position":
                        effector.Type = Protores.V1.EffectorType.Position;
                        effector.TargetPosition = Vec3(entry.GetProperty("position"));
                        break;
                    case "rotation":
                        effector.Type = Protores.V1.EffectorType.Rotation;
                        var q = Floats(entry.GetProperty("rotation"));
                        effector.Rotation = new Protores.V1.Quaternion { X = q[0], Y = q[1], Z = q[2], W = q[3] };
                        break;
                    case "look_at":
                        effector.Type = Protores.V1.EffectorType.LookAt;
                        effector.TargetPosition = Vec3(entry.GetProperty("target"));
                        effector.LookAtDirection = Vec3(entry.GetProperty("direction"));
                        break;
                    default:
                        throw new FormatException("unknown effector type in " + path);
                }
                if (entry.TryGetProperty("tolerance", out var tolerance)) effector.Tolerance = tolerance.GetSingle();
                if (entry.TryGetProperty("weight", out var weight)) effector.Weight = weight.GetSingle();
                result.Add(effector);
            }
            return result;
        }

        /// <summary>A wire vector from a numerics one.</summary>
        public static Protores.V1.Vec3 ToMessage(Vector3 v) => new Protores.V1.Vec3 { X = v.X, Y = v.Y, Z = v.Z };

        private static Protores.V1.Vec3 Vec3(JsonElement element)
        {
            var v = Floats(element);
            return new Protores.V1.Vec3 { X = v[0], Y = v[1], Z = v[2] };
        }

        private static float[] Floats(JsonElement element)
        {
            var values = new List<float>();
            foreach (var item in element.EnumerateArray()) values.Add(item.GetSingle());
            return values.ToArray();
        }
    }
}
