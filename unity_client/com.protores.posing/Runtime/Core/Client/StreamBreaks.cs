#nullable enable
using System;
using System.IO;
using System.Net.Http;
using Grpc.Core;

namespace ProtoRes.Posing.Client
{
    /// <summary>Which stream failures a reconnect can fix.</summary>
    internal static class StreamBreaks
    {
        /// <summary>
        /// True for <see cref="StatusCode.Unavailable"/> and <see cref="StatusCode.Aborted"/>, and for
        /// Internal/Unknown/Cancelled caused by the transport (connection reset, server gone).
        /// </summary>
        public static bool IsReconnectable(Exception error)
        {
            if (!(error is PoseServiceException service))
                return false;
            switch (service.StatusCode)
            {
                case StatusCode.Unavailable:
                case StatusCode.Aborted:
                    return true;
                case StatusCode.Internal:
                case StatusCode.Unknown:
                case StatusCode.Cancelled:
                    // The transport's own failures come through as these with an I/O or HTTP
                    // exception inside.
                    return HasTransportCause(service);
                default:
                    return false;
            }
        }

        /// <summary>An I/O, HTTP or socket failure.</summary>
        public static bool IsTransportError(Exception error) =>
            error is IOException || error is HttpRequestException || error is System.Net.Sockets.SocketException;

        private static bool HasTransportCause(Exception error)
        {
            for (var e = error.InnerException; e != null; e = e.InnerException)
            {
                if (IsTransportError(e))
                    return true;
                if (e is RpcException rpc && rpc.Status.DebugException != null && IsTransportError(rpc.Status.DebugException))
                    return true;
            }
            return false;
        }
    }
}
