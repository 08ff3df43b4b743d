using System;
using System.Diagnostics;
using System.IO;
using System.Linq;
using ProtoRes.Posing.Tests.Support;
using Xunit;

namespace ProtoRes.Posing.Tests.CompileCheck
{
    /// <summary>
    /// Builds the compile check once on a scratch copy of the package with four mistakes Unity
    /// would reject, and asserts that each fails here too, with Unity's compiler error.
    /// Two builds (~30 s), shared by the tests; trait Category=CompileCheck to filter it out.
    /// </summary>
    [Trait("Category", "CompileCheck")]
    public class CompileCheckBitesTests : IClassFixture<CompileCheckBitesTests.ScratchBuild>
    {
        private readonly ScratchBuild _build;

        public CompileCheckBitesTests(ScratchBuild build) => _build = build;

        [Fact]
        public void RandomUnderUsingSystemAndUsingUnityEngineIsAmbiguous() =>
            AssertFails("ScratchRandom.cs", "CS0104", "'Random' is an ambiguous reference between 'UnityEngine.Random' and 'System.Random'");

        [Fact]
        public void TheEditorAssemblyDoesNotSeeYetAnotherHttpHandler() =>
            AssertFails("ScratchYahh.cs", "CS0246", "'Cysharp'");

        [Fact]
        public void TheEditorAssemblyDoesNotSeeTheRuntimeAssemblysInternals() =>
            AssertFails("ScratchInternal.cs", "CS0122", "'PosingPlayerLifecycle' is inaccessible");

        [Fact]
        public void TheTestAssemblySeesOnlyItsPrecompiledReferences() =>
            // overrideReferences: nunit.framework only, so no Google.Protobuf (CS0103 for a name in an expression).
            AssertFails("ScratchProtobuf.cs", "CS0103", "'Google'");

        [Fact]
        public void NothingElseFails()
        {
            var errors = _build.Output.Split('\n').Where(line => line.Contains(": error ")).ToList();
            Assert.NotEmpty(errors);
            Assert.All(errors, line => Assert.Contains("Scratch", line.Split(": error ")[0]));
        }

        private void AssertFails(string file, string code, string message)
        {
            Assert.NotEqual(0, _build.ExitCode);
            var line = _build.Output.Split('\n').FirstOrDefault(l => l.Contains(file + "(") && l.Contains("error " + code));
            Assert.True(line != null, $"no {code} in {file}; the build said:\n{_build.Output}");
            Assert.Contains(message, line);
        }

        /// <summary>The scratch copy and the result of building it.</summary>
        public sealed class ScratchBuild : IDisposable
        {
            private readonly string _root = Path.Combine(Path.GetTempPath(), "protores-compilecheck-" + Guid.NewGuid().ToString("N"));

            public ScratchBuild()
            {
                var unityClient = RepositoryPaths.Get("unity_client");
                Copy(Path.Combine(unityClient, "com.protores.posing"), Path.Combine(_root, "com.protores.posing"));
                Copy(Path.Combine(unityClient, "dotnet"), Path.Combine(_root, "dotnet"));
                File.Copy(Path.Combine(unityClient, ".editorconfig"), Path.Combine(_root, ".editorconfig"));

                var package = Path.Combine(_root, "com.protores.posing");
                File.WriteAllText(Path.Combine(package, "Samples~", "ScratchRandom.cs"),
                    "using System;\nusing UnityEngine;\npublic static class ScratchRandom { public static object Make() => new Random(); }\n");
                File.WriteAllText(Path.Combine(package, "Editor", "ScratchYahh.cs"),
                    "internal static class ScratchYahh { public static object Make() => new Cysharp.Net.Http.YetAnotherHttpHandler(); }\n");
                File.WriteAllText(Path.Combine(package, "Editor", "ScratchInternal.cs"),
                    "internal static class ScratchInternal { public static string Name() => nameof(ProtoRes.Posing.Unity.PosingPlayerLifecycle); }\n");
                File.WriteAllText(Path.Combine(package, "Tests", "Editor", "ScratchProtobuf.cs"),
                    "internal static class ScratchProtobuf { public static object Make() => Google.Protobuf.ByteString.Empty; }\n");

                // The leaves: each builds what it references (core, runtime assembly, stubs). The
                // test assembly references the editor assembly, so it is built second, after the
                // editor's two mistakes are taken out again (else it would not be compiled at all).
                var checkRoot = Path.Combine(_root, "dotnet", "ProtoRes.Posing.UnityCompileCheck");
                File.WriteAllText(Path.Combine(checkRoot, "Scratch.slnx"),
                    "<Solution>\n" +
                    "  <Project Path=\"ProtoRes.Posing.Editor/ProtoRes.Posing.Editor.csproj\" />\n" +
                    "  <Project Path=\"Samples/Assembly-CSharp.csproj\" />\n" +
                    "</Solution>\n");
                var first = Build(checkRoot, "Scratch.slnx");
                File.Delete(Path.Combine(package, "Editor", "ScratchYahh.cs"));
                File.Delete(Path.Combine(package, "Editor", "ScratchInternal.cs"));
                var second = Build(checkRoot, Path.Combine("ProtoRes.Posing.Editor.Tests", "ProtoRes.Posing.Editor.Tests.csproj"));
                Output = first.Output + second.Output;
                // Both builds must fail: ExitCode is 0 unless both did.
                ExitCode = first.ExitCode != 0 && second.ExitCode != 0 ? first.ExitCode : 0;
            }

            private static (string Output, int ExitCode) Build(string directory, string target)
            {
                var dotnet = Environment.GetEnvironmentVariable("DOTNET_HOST_PATH");
                var start = new ProcessStartInfo(string.IsNullOrEmpty(dotnet) ? "dotnet" : dotnet)
                {
                    WorkingDirectory = directory,
                    RedirectStandardOutput = true,
                    RedirectStandardError = true,
                    UseShellExecute = false,
                };
                foreach (var arg in new[] { "build", target, "-c", "Release", "-v", "q", "-nologo", "-clp:NoSummary" })
                    start.ArgumentList.Add(arg);
                using var process = Process.Start(start)!;
                var stderr = process.StandardError.ReadToEndAsync();
                var output = process.StandardOutput.ReadToEnd() + stderr.Result;
                if (!process.WaitForExit(300_000))
                {
                    process.Kill(entireProcessTree: true);
                    throw new TimeoutException("the scratch build took over 5 minutes:\n" + output);
                }
                return (output, process.ExitCode);
            }

            public string Output { get; }

            public int ExitCode { get; }

            public void Dispose()
            {
                try
                {
                    Directory.Delete(_root, recursive: true);
                }
                catch (IOException)
                {
                    // A build server may still hold a file for a moment; the temp folder is the OS's to clean.
                }
            }

            internal static void Copy(string from, string to)
            {
                foreach (var directory in Directory.GetDirectories(from, "*", SearchOption.AllDirectories))
                {
                    var relative = Path.GetRelativePath(from, directory);
                    if (!IsBuildOutput(relative))
                        Directory.CreateDirectory(Path.Combine(to, relative));
                }
                Directory.CreateDirectory(to);
                foreach (var file in Directory.GetFiles(from, "*", SearchOption.AllDirectories))
                {
                    var relative = Path.GetRelativePath(from, file);
                    if (!IsBuildOutput(relative))
                        File.Copy(file, Path.Combine(to, relative));
                }
            }

            private static bool IsBuildOutput(string relative) =>
                relative.Split(Path.DirectorySeparatorChar).Any(part => part == "bin" || part == "obj" || part == "TestResults");
        }
    }
}
