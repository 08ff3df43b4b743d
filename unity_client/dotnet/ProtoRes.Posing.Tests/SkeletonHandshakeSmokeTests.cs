using System.Net.Http;
using System.Threading.Tasks;
using Grpc.Net.Client;
using ProtoRes.Posing.Kinematics;
using ProtoRes.Posing.Tests.Support;
using Xunit;

namespace ProtoRes.Posing.Tests
{
    /// <summary>The generated stubs reach the real server over h2c: the base the rest builds on.</summary>
    public class SkeletonHandshakeSmokeTests
    {
        [Fact]
        public async Task GeneratedClientReadsTheShippedSkeleton()
        {
            using var server = ProtoresServer.Start();
            using var channel = GrpcChannel.ForAddress(server.Uri, new GrpcChannelOptions { HttpHandler = new SocketsHttpHandler() });
            var stub = new Protores.V1.PoseService.PoseServiceClient(channel);
            var info = await stub.GetInfoAsync(new Protores.V1.GetInfoRequest());
            Assert.Equal(1u, info.ProtocolMajor);
            var skeleton = ServerSkeleton.FromMessage(await stub.GetSkeletonAsync(new Protores.V1.GetSkeletonRequest()));
            Assert.Equal(19, skeleton.JointCount);
            Assert.Equal("hip", skeleton.JointNames[0]);
            Assert.Equal(skeleton.IndexOf("lShin"), skeleton.Parents[skeleton.IndexOf("lFoot")]);
        }
    }
}
