using System;
using System.IO;
using System.Linq;
using System.Reflection;

namespace ProtoRes.Posing.Tests.Support
{
    /// <summary>Paths inside the repository: recorded at build time, else found by walking up from the test assembly.</summary>
    public static class RepositoryPaths
    {
        private static readonly Lazy<string> RootPath = new Lazy<string>(FindRoot);

        /// <summary>The repository root (the folder holding <c>proto/protores/v1</c>).</summary>
        public static string Root => RootPath.Value;

        /// <summary>A path relative to the repository root.</summary>
        public static string Get(params string[] parts) => Path.Combine(Root, Path.Combine(parts));

        private static string FindRoot()
        {
            var built = typeof(RepositoryPaths).Assembly.GetCustomAttributes<AssemblyMetadataAttribute>()
                .FirstOrDefault(a => a.Key == "RepositoryRoot")?.Value;
            if (built != null && Directory.Exists(Path.Combine(built, "proto", "protores", "v1")))
                return built;
            for (var folder = new DirectoryInfo(AppContext.BaseDirectory); folder != null; folder = folder.Parent)
                if (Directory.Exists(Path.Combine(folder.FullName, "proto", "protores", "v1")))
                    return folder.FullName;
            throw new DirectoryNotFoundException("no proto/protores/v1 above " + AppContext.BaseDirectory);
        }
    }
}
