using System;
using System.Diagnostics;
using System.IO;
using System.Linq;
using ProtoRes.Posing.Tests.Support;
using Xunit;

namespace ProtoRes.Posing.Tests.CompileCheck
{
    /// <summary>
    /// Builds the core (<c>dotnet/ProtoRes.Posing.Core</c>) once on a scratch copy with a public
    /// member added to a core type and a baseline line left for a member that does not exist,
    /// and asserts that the PublicAPI analyzer fails the build for each (RS0016, RS0017): a
    /// change of the public surface cannot slip past PublicAPI.Shipped.txt.
    /// One build (~15 s), shared by the tests; trait Category=CompileCheck to filter it out.
    /// </summary>
    [Trait("Category", "CompileCheck")]
    public class PublicApiBitesTests : IClassFixture<PublicApiBitesTests.ScratchCoreBuild>
    {
        // What the scratch copy adds; neither is in the real code or baseline.
        private const string AddedMember = "ScratchAddedMember";
        private const string StaleLine = "ProtoRes.Posing.ProtoResException.ScratchRemovedMember.get -> int";

        private readonly ScratchCoreBuild _build;

        public PublicApiBitesTests(ScratchCoreBuild build) => _build = build;

        [Fact]
        public void APublicMemberMissingFromTheBaselineFailsWithRS0016()
        {
            var line = ErrorLine("RS0016");
            Assert.Contains("ProtoResException.cs(", line);
            Assert.Contains(AddedMember, line);
        }

        [Fact]
        public void ABaselineLineForAMemberThatIsGoneFailsWithRS0017()
        {
            var line = ErrorLine("RS0017");
            Assert.Contains("ScratchRemovedMember", line);
        }

        [Fact]
        public void NothingElseFails()
        {
            var errors = _build.Output.Split('\n').Where(l => l.Contains(": error ")).ToList();
            Assert.NotEmpty(errors);
            Assert.All(errors, l => Assert.True(l.Contains("error RS0016") || l.Contains("error RS0017"), l));
        }

        private string ErrorLine(string code)
        {
            Assert.NotEqual(0, _build.ExitCode);
            var line = _build.Output.Split('\n').FirstOrDefault(l => l.Contains("error " + code));
            Assert.True(line != null, $"no {code}; the build said:\n{_build.Output}");
            return line!;
        }

        /// <summary>The scratch copy and the result of building its core.</summary>
        public sealed class ScratchCoreBuild : IDisposable
        {
            private readonly string _root = Path.Combine(Path.GetTempPath(), "protores-publicapi-" + Guid.NewGuid().ToString("N"));

            public ScratchCoreBuild()
            {
                var unityClient = RepositoryPaths.Get("unity_client");
                CompileCheckBitesTests.ScratchBuild.Copy(Path.Combine(unityClient, "com.protores.posing"), Path.Combine(_root, "com.protores.posing"));
                CompileCheckBitesTests.ScratchBuild.Copy(Path.Combine(unityClient, "dotnet"), Path.Combine(_root, "dotnet"));
                File.Copy(Path.Combine(unityClient, ".editorconfig"), Path.Combine(_root, ".editorconfig"));

                // A public member on an existing core type (documented, so only the analyzer objects).
                var exception = Path.Combine(_root, "com.protores.posing", "Runtime", "Core", "ProtoResException.cs");
                var source = File.ReadAllText(exception);
                const string anchor = "    public abstract class ProtoResException : Exception\n    {\n";
                Assert.Contains(anchor, source);
                File.WriteAllText(exception, source.Replace(anchor,
                    anchor + "        /// <summary>Scratch.</summary>\n        public int " + AddedMember + " => 0;\n\n"));

                // A baseline line for a member the code does not have.
                var core = Path.Combine(_root, "dotnet", "ProtoRes.Posing.Core");
                File.AppendAllText(Path.Combine(core, "PublicAPI.Shipped.txt"), StaleLine + "\n");

                var dotnet = Environment.GetEnvironmentVariable("DOTNET_HOST_PATH");
                var start = new ProcessStartInfo(string.IsNullOrEmpty(dotnet) ? "dotnet" : dotnet)
                {
                    WorkingDirectory = core,
                    RedirectStandardOutput = true,
                    RedirectStandardError = true,
                    UseShellExecute = false,
                };
                foreach (var arg in new[] { "build", "ProtoRes.Posing.Core.csproj", "-c", "Release", "-v", "q", "-nologo", "-clp:NoSummary" })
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
        }
    }
}
