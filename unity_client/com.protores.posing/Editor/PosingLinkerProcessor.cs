#nullable enable
using System.IO;
using ProtoRes.Posing.Builds;
using UnityEditor.Build;
using UnityEditor.Build.Reporting;
using UnityEditor.UnityLinker;

namespace ProtoRes.Posing.Editor
{
    /// <summary>
    /// Hands the package's <c>link.xml</c> (<see cref="PlayerLinkXml"/>) to the linker of every
    /// player build. Unity collects <c>link.xml</c> files only under <c>Assets/</c>, never from an
    /// installed package, so a package adds its own through this callback.
    /// </summary>
    internal sealed class PosingLinkerProcessor : IUnityLinkerProcessor
    {
        /// <inheritdoc />
        public int callbackOrder => 0;

        /// <inheritdoc />
        public string GenerateAdditionalLinkXmlFile(BuildReport report, UnityLinkerBuildPipelineData data)
        {
            // The editor's working directory is the project folder; Library/ outlives the build
            // and stays out of version control.
            return PlayerLinkXml.WriteTo(Path.Combine(Directory.GetCurrentDirectory(), "Library", "ProtoRes.Posing"));
        }
    }
}
