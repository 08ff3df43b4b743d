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
    /// One build (~20 s), shared by the tests; trait Category=CompileCheck to filter it out.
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

                // The three leaves: each builds what it references (core, runtime assembly, stubs).
                var checkRoot = Path.Combine(_root, "dotnet", "ProtoRes.Posing.UnityCompileCheck");
                File.WriteAllText(Path.Combine(checkRoot, "Scratch.slnx"),
                    "<Solution>\n" +
                    "  <Project Path=\"ProtoRes.Posing.Editor/ProtoRes.Posing.Editor.csproj\" />\n" +
                    "  <Project Path=\"Samples/Assembly-CSharp.csproj\" />\n" +
                    "  <Project Path=\"ProtoRes.Posing.Editor.Tests/ProtoRes.Posing.Editor.Tests.csproj\" />\n" +
                    "</Solution>\n");

                var dotnet = Environment.GetEnvironmentVariable("DOTNET_HOST_PATH");
                var start = new ProcessStartInfo(string.IsNullOrEmpty(dotnet) ? "dotnet" : dotnet)
                {
                    WorkingDirectory = checkRoot,
                    RedirectStandardOutput = true,
                    RedirectStandardError = true,
                    UseShellExecute = false,
                };
                foreach (var arg in new[] { "build", "Scratch.slnx", "-c", "Release", "-v", "q", "-nologo", "-clp:NoSummary" })
                    start.ArgumentList.Add(arg);
                using var process = Process.Start(start)!;
                var stderr = process.StandardError.ReadToEndAsync();
                Output = process.StandardOutput.ReadToEnd() + stderr.Result;
                if (!process.WaitForExit(300_000))
                {
                    process.Kill(entireProcessTree: true);
                    throw new TimeoutException("the scratch build took over 5 minutes:\n" + Output);
                }
                ExitCode = process.ExitCode;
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
