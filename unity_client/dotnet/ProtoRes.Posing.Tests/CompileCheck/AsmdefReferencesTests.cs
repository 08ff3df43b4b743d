using System;
using System.Collections.Generic;
using System.IO;
using System.Linq;
using System.Text.Json;
using System.Xml.Linq;
using ProtoRes.Posing.Tests.Support;
using Xunit;

namespace ProtoRes.Posing.Tests.CompileCheck
{
    /// <summary>
    /// Each compile-check project references exactly what its asmdef gives the assembly in Unity,
    /// and every asmdef of the package has one (ProtoRes.Posing.UnityCompileCheck/README.md).
    /// </summary>
    public class AsmdefReferencesTests
    {
        private static readonly string Dotnet = RepositoryPaths.Get("unity_client", "dotnet");
        private static readonly string Package = RepositoryPaths.Get("unity_client", "com.protores.posing");
        private static readonly string CheckRoot = Path.Combine(Dotnet, "ProtoRes.Posing.UnityCompileCheck");

        private sealed class CheckProject
        {
            public CheckProject(string path)
            {
                Path = path;
                var xml = XDocument.Load(path);
                string? Property(string name) => xml.Descendants(name).Select(e => e.Value.Trim()).LastOrDefault();
                AssemblyName = Property("AssemblyName") ?? System.IO.Path.GetFileNameWithoutExtension(path);
                Asmdef = Property("UnityAsmdef");
                OverrideReferences = Property("UnityOverrideReferences") == "true";
                Precompiled = (Property("UnityPrecompiledReferences") ?? "")
                    .Split(';', StringSplitOptions.RemoveEmptyEntries).ToHashSet();
                Defines = (Property("DefineConstants") ?? "").Split(';', StringSplitOptions.RemoveEmptyEntries).ToHashSet();
                References = xml.Descendants("ProjectReference")
                    .Select(e => ReferencedAssemblyName(path, e.Attribute("Include")!.Value))
                    .ToHashSet();
                Packages = xml.Descendants("PackageReference").Select(e => e.Attribute("Include")!.Value).ToHashSet();
            }

            public string Path { get; }
            public string AssemblyName { get; }
            public string? Asmdef { get; }
            public bool OverrideReferences { get; }
            public HashSet<string> Precompiled { get; }
            public HashSet<string> Defines { get; }
            public HashSet<string> References { get; }
            public HashSet<string> Packages { get; }
        }

        private static string ReferencedAssemblyName(string project, string include)
        {
            var resolved = include
                .Replace("$(CoreProject)", System.IO.Path.Combine(Dotnet, "ProtoRes.Posing.Core", "ProtoRes.Posing.Core.csproj"))
                .Replace("$(StubsRoot)", System.IO.Path.Combine(CheckRoot, "Stubs") + "/");
            var full = System.IO.Path.GetFullPath(resolved, System.IO.Path.GetDirectoryName(project)!);
            Assert.True(File.Exists(full), $"{project} references {include}, which is not there");
            return XDocument.Load(full).Descendants("AssemblyName").Select(e => e.Value.Trim()).LastOrDefault()
                   ?? System.IO.Path.GetFileNameWithoutExtension(full);
        }

        private static List<CheckProject> CheckProjects() =>
            Directory.GetFiles(CheckRoot, "*.csproj", SearchOption.AllDirectories)
                .Where(p => !p.Contains(System.IO.Path.DirectorySeparatorChar + "Stubs" + System.IO.Path.DirectorySeparatorChar))
                .Where(p => !p.Contains(System.IO.Path.DirectorySeparatorChar + "obj" + System.IO.Path.DirectorySeparatorChar))
                .Select(p => new CheckProject(p)).ToList();

        private static JsonElement ReadAsmdef(string relative) =>
            JsonDocument.Parse(File.ReadAllText(System.IO.Path.Combine(Package, relative))).RootElement;

        private static IEnumerable<string> Strings(JsonElement asmdef, string name) =>
            asmdef.TryGetProperty(name, out var value) ? value.EnumerateArray().Select(v => v.GetString()!) : Array.Empty<string>();

        private static bool EditorOnly(JsonElement asmdef) => Strings(asmdef, "includePlatforms").SequenceEqual(new[] { "Editor" });

        public static IEnumerable<object[]> AsmdefProjects() =>
            CheckProjects().Where(p => p.Asmdef != null).Select(p => new object[] { p.AssemblyName });

        [Fact]
        public void EveryAsmdefOfThePackageHasACheckProject()
        {
            var asmdefs = Directory.GetFiles(Package, "*.asmdef", SearchOption.AllDirectories)
                .Select(p => System.IO.Path.GetRelativePath(Package, p).Replace('\\', '/'))
                .OrderBy(p => p).ToList();
            var checkedOnes = CheckProjects().Where(p => p.Asmdef != null).Select(p => p.Asmdef!).OrderBy(p => p).ToList();
            Assert.Equal(asmdefs, checkedOnes);
        }

        [Theory]
        [MemberData(nameof(AsmdefProjects))]
        public void TheProjectReferencesExactlyWhatItsAsmdefReferences(string assemblyName)
        {
            var project = CheckProjects().Single(p => p.AssemblyName == assemblyName);
            var asmdef = ReadAsmdef(project.Asmdef!);
            Assert.Equal(asmdef.GetProperty("name").GetString(), project.AssemblyName);

            var expected = Strings(asmdef, "references").ToHashSet();
            if (!asmdef.TryGetProperty("noEngineReferences", out var noEngine) || !noEngine.GetBoolean())
                expected.Add("UnityEngine");
            if (EditorOnly(asmdef))
                expected.Add("UnityEditor");
            Assert.Equal(expected.OrderBy(s => s), project.References.OrderBy(s => s));

            var overrides = asmdef.TryGetProperty("overrideReferences", out var o) && o.GetBoolean();
            Assert.Equal(overrides, project.OverrideReferences);
            if (overrides)
            {
                var precompiled = Strings(asmdef, "precompiledReferences")
                    .Select(dll => dll.EndsWith(".dll", StringComparison.Ordinal) ? dll[..^4] : dll).ToHashSet();
                Assert.Equal(precompiled.OrderBy(s => s), project.Precompiled.OrderBy(s => s));
            }
            foreach (var constraint in Strings(asmdef, "defineConstraints"))
                Assert.Contains(constraint, project.Defines);
            Assert.Equal(EditorOnly(asmdef), project.Defines.Contains("UNITY_EDITOR"));
        }

        [Fact]
        public void TheSamplesSeeWhatAssemblyCSharpSees()
        {
            // Assembly-CSharp references every autoReferenced asmdef a player has (not editor-only ones).
            var samples = CheckProjects().Single(p => p.AssemblyName == "Assembly-CSharp");
            var expected = Directory.GetFiles(Package, "*.asmdef", SearchOption.AllDirectories)
                .Select(p => JsonDocument.Parse(File.ReadAllText(p)).RootElement)
                .Where(a => !EditorOnly(a) && (!a.TryGetProperty("autoReferenced", out var auto) || auto.GetBoolean()))
                .Select(a => a.GetProperty("name").GetString()!)
                .Append("UnityEngine").OrderBy(s => s);
            Assert.Equal(expected, samples.References.OrderBy(s => s));
        }

        [Fact]
        public void TheSolutionBuildsEveryProject()
        {
            var solution = XDocument.Load(System.IO.Path.Combine(Dotnet, "ProtoRes.Posing.slnx"));
            var listed = solution.Descendants("Project")
                .Select(e => System.IO.Path.GetFullPath(e.Attribute("Path")!.Value, Dotnet)).OrderBy(p => p).ToList();
            var onDisk = Directory.GetFiles(Dotnet, "*.csproj", SearchOption.AllDirectories)
                .Where(p => !p.Split(System.IO.Path.DirectorySeparatorChar).Any(part => part == "obj" || part == "bin"))
                .OrderBy(p => p).ToList();
            Assert.Equal(onDisk, listed);
        }
    }
}
