// Compile check only. The package's tests use nothing of UnityEditor.TestRunner yet; declare what they
// start to use in a file UnityEditor.TestRunner.<Namespace>.cs beside this one (see ../../README.md).
namespace UnityEditor.TestTools
{
    internal static class CompileCheckPlaceholder
    {
    }
}
