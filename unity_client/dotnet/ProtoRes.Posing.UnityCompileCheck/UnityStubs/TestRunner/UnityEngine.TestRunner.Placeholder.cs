// Compile check only. The package's tests use nothing of UnityEngine.TestRunner yet; declare what they
// start to use in a file UnityEngine.TestRunner.<Namespace>.cs beside this one (see ../../README.md).
namespace UnityEngine.TestTools
{
    internal static class CompileCheckPlaceholder
    {
    }
}
