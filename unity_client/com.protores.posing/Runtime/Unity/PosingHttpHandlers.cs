#nullable enable
using System;
using System.Net.Http;
using System.Reflection;

namespace ProtoRes.Posing.Unity
{
    /// <summary>
    /// Creates the <see cref="HttpMessageHandler"/> the core needs. Unity's own HttpClient (Mono)
    /// has no HTTP/2, so gRPC needs Cysharp's YetAnotherHttpHandler (YAHH) with
    /// <c>Http2Only = true</c> (plaintext h2c to a local server). With the define
    /// <c>PROTORES_YAHH</c> (set by the runtime asmdef's versionDefines when the
    /// <c>com.cysharp.yetanotherhttphandler</c> package is installed) it is constructed directly;
    /// otherwise it is looked up by reflection, and when absent a clear error replaces
    /// Grpc.Net.Client's bare PlatformNotSupportedException.
    /// </summary>
    public static class PosingHttpHandlers
    {
        private const string YahhTypeName = "Cysharp.Net.Http.YetAnotherHttpHandler, Cysharp.Net.Http.YetAnotherHttpHandler";

        /// <summary>
        /// Replaces the default factory (e.g. Unity 6.5's UnityHttpMessageHandler, or a handler
        /// with a custom root certificate); null = the default.
        /// </summary>
        public static Func<HttpMessageHandler>? Factory { get; set; }

        /// <summary>A new handler for one connection; throws <see cref="InvalidOperationException"/> with install steps when none is available.</summary>
        public static HttpMessageHandler Create()
        {
            var factory = Factory;
            if (factory != null)
                return factory();
#if PROTORES_YAHH
            return new Cysharp.Net.Http.YetAnotherHttpHandler { Http2Only = true };
#else
            return CreateByReflection();
#endif
        }

        // Used when the define is missing (YAHH installed another way, e.g. as plugins).
        private static HttpMessageHandler CreateByReflection()
        {
            var type = Type.GetType(YahhTypeName, throwOnError: false);
            if (type == null || !typeof(HttpMessageHandler).IsAssignableFrom(type))
                throw new InvalidOperationException(
                    "ProtoRes Posing needs an HTTP/2 handler: install Cysharp YetAnotherHttpHandler "
                    + "(Packages/manifest.json: com.cysharp.yetanotherhttphandler and its .dependencies package, by git URL; "
                    + "see the package documentation). Unity's built-in HttpClient cannot speak gRPC (PlatformNotSupportedException).");
            var handler = (HttpMessageHandler)Activator.CreateInstance(type)!;
            var http2Only = type.GetProperty("Http2Only", BindingFlags.Public | BindingFlags.Instance);
            http2Only?.SetValue(handler, true);
            return handler;
        }
    }
}
