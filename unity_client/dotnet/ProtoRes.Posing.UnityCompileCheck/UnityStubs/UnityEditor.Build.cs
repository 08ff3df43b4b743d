// Compile check only: declarations written from Unity's public docs and its C# reference source
// (names and signatures only); never shipped; proves nothing about Unity's behaviour.
// (Only the members the ProtoRes Unity layer uses, with their full overload sets; every body throws.)
#pragma warning disable CS0067, CS0660, CS0661, CS8618, CS1591
namespace UnityEditor.Build
{
    public interface IOrderedCallback
    {
        int callbackOrder { get; }
    }

    public interface IUnityLinkerProcessor : IOrderedCallback
    {
        string GenerateAdditionalLinkXmlFile(UnityEditor.Build.Reporting.BuildReport report, UnityEditor.UnityLinker.UnityLinkerBuildPipelineData data);
    }
}

namespace UnityEditor.Build.Reporting
{
    public sealed class BuildReport : UnityEngine.Object
    {
    }
}

namespace UnityEditor.UnityLinker
{
    public sealed class UnityLinkerBuildPipelineData
    {
    }
}
