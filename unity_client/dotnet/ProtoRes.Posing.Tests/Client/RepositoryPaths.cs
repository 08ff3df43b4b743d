using System.IO;
using System.Runtime.CompilerServices;

namespace ProtoRes.Posing.Tests.Client
{
    /// <summary>Paths in the repository (found from this source file, since build outputs may live elsewhere).</summary>
    public static class RepositoryPaths
    {
        /// <summary>The repository root.</summary>
        public static string Root => FindRoot();

        private static string FindRoot([CallerFilePath] string thisFile = "")
        {
            // .../unity_client/dotnet/ProtoRes.Posing.Tests/Client/RepositoryPaths.cs
            var directory = new DirectoryInfo(Path.GetDirectoryName(thisFile)!);
            while (directory != null && !File.Exists(Path.Combine(directory.FullName, "examples", "effectors.json")))
                directory = directory.Parent;
            return directory?.FullName ?? throw new DirectoryNotFoundException("repository root (examples/effectors.json) not found above " + thisFile);
        }
    }
}
