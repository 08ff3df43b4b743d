using System;
using System.IO;
using System.Linq;
using System.Security.Cryptography;
using System.Text.RegularExpressions;
using ProtoRes.Posing.Tests.Support;
using Xunit;

namespace ProtoRes.Posing.Tests
{
    /// <summary>
    /// The checked-in C# code (Runtime/Core/Generated) matches proto/: the hash that
    /// scripts/generate_proto.sh recorded, and every message, enum and rpc of the .proto text
    /// present in the compiled descriptor.
    /// </summary>
    public class GeneratedCodeFreshnessTests
    {
        private static readonly string Generated =
            RepositoryPaths.Get("unity_client", "com.protores.posing", "Runtime", "Core", "Generated");

        [Fact]
        public void RecordedHashEqualsTheProtoSources()
        {
            var protoRoot = RepositoryPaths.Get("proto");
            var expected = Directory.GetFiles(Path.Combine(protoRoot, "protores", "v1"), "*.proto")
                .OrderBy(path => path, StringComparer.Ordinal)
                .Select(path => $"{Sha256(path)}  {Path.GetRelativePath(protoRoot, path).Replace('\\', '/')}\n");
            Assert.True(string.Concat(expected) == File.ReadAllText(Path.Combine(Generated, "PROTO_SHA256")),
                "the .proto changed since the C# code was generated: run scripts/generate_proto.sh");
        }

        [Fact]
        public void DescriptorDeclaresEverythingInTheProto()
        {
            var text = Regex.Replace(File.ReadAllText(RepositoryPaths.Get("proto", "protores", "v1", "protores.proto")),
                "//[^\n]*", "");
            var file = Protores.V1.ProtoresReflection.Descriptor;
            foreach (Match match in Regex.Matches(text, @"\bmessage\s+(\w+)"))
                Assert.NotNull(file.MessageTypes.FirstOrDefault(m => m.Name == match.Groups[1].Value));
            foreach (Match match in Regex.Matches(text, @"\benum\s+(\w+)"))
                Assert.NotNull(file.EnumTypes.FirstOrDefault(e => e.Name == match.Groups[1].Value));
            var service = Assert.Single(file.Services);
            var rpcs = Regex.Matches(text, @"rpc\s+(\w+)\s*\(").Select(m => m.Groups[1].Value).OrderBy(n => n);
            Assert.Equal(rpcs, service.Methods.Select(m => m.Name).OrderBy(n => n));
            var effector = file.MessageTypes.First(m => m.Name == "Effector");
            Assert.Equal(8, effector.Fields.InFieldNumberOrder().Count);
        }

        private static string Sha256(string path)
        {
            using var sha = SHA256.Create();
            using var stream = File.OpenRead(path);
            return string.Concat(sha.ComputeHash(stream).Select(b => b.ToString("x2")));
        }
    }
}
