#nullable enable
using System;
using Grpc.Core;

namespace ProtoRes.Posing.Client
{
    /// <summary>
    /// A call to the pose service failed. <see cref="StatusCode"/> is the gRPC status and
    /// <see cref="Detail"/> the server's own message, e.g. <c>effectors[3].rotation: zero quaternion</c>.
    /// </summary>
    public sealed class PoseServiceException : ProtoResException
    {
        /// <summary>The gRPC status code (e.g. <see cref="Grpc.Core.StatusCode.InvalidArgument"/>).</summary>
        public StatusCode StatusCode { get; }

        /// <summary>The status detail as the server (or the transport) wrote it.</summary>
        public string Detail { get; }

        /// <summary>Which call failed, e.g. "Solve" or "SolveStream".</summary>
        public string Operation { get; }

        /// <summary>The server address the call went to, when known.</summary>
        public string? Address { get; }

        /// <summary>Builds the exception; the message reads "<c>Operation failed (StatusCode): Detail</c>".</summary>
        public PoseServiceException(string operation, StatusCode statusCode, string detail, Exception? innerException = null)
            : this(operation, statusCode, detail, null, innerException)
        {
        }

        /// <summary>
        /// Builds the exception naming the server: "<c>Operation at ADDRESS failed (StatusCode): Detail</c>".
        /// <see cref="Detail"/> stays exactly the status detail.
        /// </summary>
        public PoseServiceException(string operation, StatusCode statusCode, string detail, string? address, Exception? innerException)
            : base($"{operation}{(string.IsNullOrEmpty(address) ? "" : " at " + address)} failed ({statusCode}): {detail}", innerException)
        {
            Operation = operation;
            StatusCode = statusCode;
            Detail = detail;
            Address = address;
        }

        /// <summary>Wraps a gRPC failure of <paramref name="operation"/>.</summary>
        public static PoseServiceException FromRpc(string operation, RpcException error) =>
            new PoseServiceException(operation, error.StatusCode, error.Status.Detail, error);
    }
}
