using System;
using System.Collections.Generic;
using System.Linq;
using System.Net.Http;
using Grpc.Net.Client;
using ProtoRes.Posing.Client;
using ProtoRes.Posing.Kinematics;

namespace ProtoRes.Posing.Tests.Support
{
    /// <summary>
    /// One real server per test class for the kinematics and retargeting tests, reached through
    /// the generated stub directly (the tests check math, not the client wrapper).
    /// </summary>
    public sealed class KinematicsServerFixture : IDisposable
    {
        private readonly ProtoresServer _server;
        private readonly GrpcChannel _channel;

        /// <summary>The generated client.</summary>
        public Protores.V1.PoseService.PoseServiceClient Stub { get; }

        /// <summary>The server's skeleton.</summary>
        public ServerSkeleton Skeleton { get; }

        /// <summary>Starts the server and reads its skeleton.</summary>
        public KinematicsServerFixture()
        {
            _server = ProtoresServer.Start();
            _channel = GrpcChannel.ForAddress(_server.Uri, new GrpcChannelOptions { HttpHandler = new SocketsHttpHandler() });
            Stub = new Protores.V1.PoseService.PoseServiceClient(_channel);
            Skeleton = ServerSkeleton.FromMessage(Stub.GetSkeleton(new Protores.V1.GetSkeletonRequest(), deadline: Deadline()));
        }

        /// <summary>A generous deadline for one call (the machine is shared).</summary>
        public static DateTime Deadline() => DateTime.UtcNow.AddSeconds(60);

        /// <summary>Solves on the server and decodes the answer.</summary>
        public SolvedPose Solve(IEnumerable<PoseEffector> effectors, int refineIterations, bool returnGlobal = true, ulong sequence = 1)
        {
            var request = new Protores.V1.SolveRequest
            {
                Sequence = sequence,
                Options = new SolveSettings(returnGlobal, refineIterations).ToMessage(),
            };
            request.Effectors.AddRange(effectors.Select(effector => effector.ToMessage()));
            return SolvedPose.FromMessage(Stub.Solve(request, deadline: Deadline()));
        }

        /// <inheritdoc />
        public void Dispose()
        {
            _channel.Dispose();
            _server.Dispose();
        }
    }
}
