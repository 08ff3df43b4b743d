using System;
using System.Globalization;
using System.Text;
using System.Text.Json;
using System.Threading.Tasks;
using ProtoRes.Posing.Client;

namespace ProtoRes.Posing.Headless
{
    /// <summary>`solve`: one unary Solve of an effector file; prints the pose in the server's frame.</summary>
    internal static class SolveCommand
    {
        public static async Task<int> RunAsync(CommandLine options)
        {
            var path = options.Text("effectors");
            var refine = options.Integer("refine", 0);
            var format = options.Text("format", "table");
            if (format != "table" && format != "json")
                throw new UsageException($"--format {format}: use table or json");
            if (refine < -1 || refine > SolveSettings.MaxRefineIterations)
                throw new UsageException($"--refine {refine}: use -1 (off), 0 (server default) or 1..{SolveSettings.MaxRefineIterations}");
            var effectors = EffectorFile.Read(path);
            var clientOptions = Connection.ReadOptions(options);
            options.RejectUnknown();
            using var client = await Connection.OpenAsync(clientOptions).ConfigureAwait(false);
            var pose = await client.SolveAsync(effectors, new SolveSettings(returnGlobal: true, refineIterations: refine))
                .ConfigureAwait(false);
            var names = client.Skeleton.JointNames;
            if (format == "json")
            {
                Console.WriteLine(PoseJson(pose, client.Skeleton));
                return 0;
            }
            var text = new StringBuilder();
            text.AppendLine(string.Format(CultureInfo.InvariantCulture,
                "model {0}: {1} effectors, {2:F1} ms solve, {3} refinement iterations (server frame: right-handed, Y up, metres)",
                pose.ModelId, effectors.Count, pose.SolveSeconds * 1000f, pose.RefineIterations));
            text.AppendLine(string.Format(CultureInfo.InvariantCulture, "root position  {0,9:F4} {1,9:F4} {2,9:F4}",
                pose.RootPosition.X, pose.RootPosition.Y, pose.RootPosition.Z));
            text.AppendLine(string.Format(CultureInfo.InvariantCulture, "{0,-12} {1,-39} {2}", "joint",
                "local rotation (x y z w)", "global position (x y z)"));
            for (var j = 0; j < names.Count; j++)
            {
                var q = pose.LocalRotations[j];
                var line = string.Format(CultureInfo.InvariantCulture, "{0,-12} {1,9:F5} {2,9:F5} {3,9:F5} {4,9:F5}",
                    names[j], q.X, q.Y, q.Z, q.W);
                if (pose.GlobalPositions != null)
                {
                    var p = pose.GlobalPositions[j];
                    line += string.Format(CultureInfo.InvariantCulture, "   {0,8:F4} {1,8:F4} {2,8:F4}", p.X, p.Y, p.Z);
                }
                text.AppendLine(line);
            }
            Console.Write(text.ToString());
            return 0;
        }

        private static string PoseJson(Kinematics.SolvedPose pose, Kinematics.ServerSkeleton skeleton)
        {
            using var stream = new System.IO.MemoryStream();
            using (var json = new Utf8JsonWriter(stream, new JsonWriterOptions { Indented = true }))
            {
                json.WriteStartObject();
                json.WriteString("units", "metres");
                json.WriteString("convention", "server frame: right-handed, Y up; quaternions (x, y, z, w); local rotations in the parent frame");
                json.WriteString("model_id", pose.ModelId);
                json.WriteNumber("refine_iterations", pose.RefineIterations);
                json.WriteNumber("solve_seconds", pose.SolveSeconds);
                json.WriteStartArray("root_position");
                json.WriteNumberValue(pose.RootPosition.X);
                json.WriteNumberValue(pose.RootPosition.Y);
                json.WriteNumberValue(pose.RootPosition.Z);
                json.WriteEndArray();
                json.WriteStartArray("joints");
                for (var j = 0; j < skeleton.JointCount; j++)
                {
                    json.WriteStartObject();
                    json.WriteString("name", skeleton.JointNames[j]);
                    json.WriteNumber("parent", skeleton.Parents[j]);
                    var q = pose.LocalRotations[j];
                    json.WriteStartArray("local_rotation");
                    json.WriteNumberValue(q.X);
                    json.WriteNumberValue(q.Y);
                    json.WriteNumberValue(q.Z);
                    json.WriteNumberValue(q.W);
                    json.WriteEndArray();
                    if (pose.GlobalPositions != null)
                    {
                        var p = pose.GlobalPositions[j];
                        json.WriteStartArray("global_position");
                        json.WriteNumberValue(p.X);
                        json.WriteNumberValue(p.Y);
                        json.WriteNumberValue(p.Z);
                        json.WriteEndArray();
                    }
                    json.WriteEndObject();
                }
                json.WriteEndArray();
                json.WriteEndObject();
            }
            return Encoding.UTF8.GetString(stream.ToArray());
        }
    }
}
