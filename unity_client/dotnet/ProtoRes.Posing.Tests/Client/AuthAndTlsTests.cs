using System;
using System.Collections.Generic;
using System.IO;
using System.Net;
using System.Net.Http;
using System.Security.Cryptography;
using System.Security.Cryptography.X509Certificates;
using System.Threading.Tasks;
using Grpc.Core;
using ProtoRes.Posing.Client;
using ProtoRes.Posing.Tests.Support;
using Xunit;

namespace ProtoRes.Posing.Tests.Client
{
    /// <summary>Bearer token metadata and TLS with a custom root against real servers.</summary>
    public class AuthAndTlsTests : IClassFixture<AuthAndTlsFixture>
    {
        private readonly AuthAndTlsFixture _fixture;
        private readonly Xunit.Abstractions.ITestOutputHelper _output;

        public AuthAndTlsTests(AuthAndTlsFixture fixture, Xunit.Abstractions.ITestOutputHelper output)
        {
            _fixture = fixture;
            _output = output;
        }

        private static PoseClientOptions Plain(Uri address, string? token = null) => new PoseClientOptions
        {
            Address = address,
            HttpHandler = new SocketsHttpHandler(),
            DisposeHttpHandler = true,
            Token = token,
            CallDeadline = TimeSpan.FromSeconds(30),
        };

        private static PoseClientOptions Tls(Uri address, X509Certificate2 root) => new PoseClientOptions
        {
            Address = address,
            HttpHandler = new SocketsHttpHandler
            {
                SslOptions = { RemoteCertificateValidationCallback = TlsTrust.CreateValidationCallback(root) },
            },
            DisposeHttpHandler = true,
            CallDeadline = TimeSpan.FromSeconds(30),
        };

        [Fact]
        public async Task WithoutTheTokenTheServerSaysUnauthenticated()
        {
            var error = await Assert.ThrowsAsync<PoseServiceException>(() => PoseClient.ConnectAsync(Plain(_fixture.TokenServer.Uri)));
            Assert.Equal(StatusCode.Unauthenticated, error.StatusCode);
            Assert.Contains("authorization: Bearer TOKEN", error.Detail);
            var wrong = await Assert.ThrowsAsync<PoseServiceException>(() =>
                PoseClient.ConnectAsync(Plain(_fixture.TokenServer.Uri, "not-the-token")));
            Assert.Equal(StatusCode.Unauthenticated, wrong.StatusCode);
        }

        [Fact]
        public async Task WithTheTokenHandshakeSolveAndStreamWork()
        {
            using var client = await PoseClient.ConnectAsync(Plain(_fixture.TokenServer.Uri, AuthAndTlsFixture.Token));
            Assert.Equal(1u, client.Info.ProtocolMajor);
            var pose = await client.SolveAsync(Poses.Reach(0.5));
            Assert.Equal(19, pose.LocalRotations.Count);
            using var session = client.StartDrag();
            var sequence = session.Send(Poses.Reach(0.6));
            Assert.Equal(sequence, (await session.WaitForAnswerAsync(sequence, TimeSpan.FromSeconds(60))).Sequence);
        }

        [Fact]
        public async Task ATokenWithWhitespaceIsRefusedBeforeAnyCall()
        {
            var error = await Assert.ThrowsAsync<ArgumentException>(() => PoseClient.ConnectAsync(Plain(_fixture.TokenServer.Uri, "two words")));
            Assert.Contains("Token", error.Message);
        }

        [Fact]
        public async Task TlsWithTheCustomRootWorks()
        {
            Assert.Equal("https", _fixture.TlsServer.Uri.Scheme);
            using var client = await PoseClient.ConnectAsync(Tls(_fixture.TlsServer.Uri, _fixture.Root));
            Assert.Equal(19, client.Skeleton.JointCount);
            var pose = await client.SolveAsync(Poses.Reach(0.5));
            Assert.Equal(19, pose.LocalRotations.Count);
            using var session = client.StartDrag();
            var sequence = session.Send(Poses.Reach(0.6));
            Assert.Equal(sequence, (await session.WaitForAnswerAsync(sequence, TimeSpan.FromSeconds(60))).Sequence);
        }

        [Fact]
        public async Task TheRootReadFromPemWorksToo()
        {
            using var root = TlsTrust.CertificateFromPem(_fixture.RootPem);
            Assert.Equal(_fixture.Root.Thumbprint, root.Thumbprint);
            using var client = await PoseClient.ConnectAsync(Tls(_fixture.TlsServer.Uri, root));
            Assert.Equal(1u, client.Info.ProtocolMajor);
        }

        [Fact]
        public async Task TlsWithAnUnrelatedRootIsRefused()
        {
            using var otherKey = ECDsa.Create(ECCurve.NamedCurves.nistP256);
            var request = new CertificateRequest("CN=ProtoRes test CA", otherKey, HashAlgorithmName.SHA256); // same name, other key
            request.CertificateExtensions.Add(new X509BasicConstraintsExtension(true, false, 0, true));
            using var other = request.CreateSelfSigned(DateTimeOffset.UtcNow.AddDays(-1), DateTimeOffset.UtcNow.AddDays(30));
            using var otherPublic = X509CertificateLoader.LoadCertificate(other.RawData);
            var error = await Assert.ThrowsAsync<PoseServiceException>(() => PoseClient.ConnectAsync(Tls(_fixture.TlsServer.Uri, otherPublic)));
            _output.WriteLine(error.Message);
            // grpc-dotnet reports a failed TLS handshake as INTERNAL (a refused connection as
            // UNAVAILABLE); the message says what happened.
            Assert.Equal(StatusCode.Internal, error.StatusCode);
            Assert.Contains("The SSL connection could not be established", error.Message);
            Assert.Contains("rejected by the provided RemoteCertificateValidationCallback", error.Message);
        }

        [Fact]
        public async Task PlainHttpToTheTlsServerFails()
        {
            var plain = new UriBuilder(_fixture.TlsServer.Uri) { Scheme = "http" }.Uri;
            var error = await Assert.ThrowsAsync<PoseServiceException>(() => PoseClient.ConnectAsync(Plain(plain)));
            // grpc-dotnet reports the TLS server's reply to an h2c preface as a broken
            // connection (Unavailable) or a protocol error (Internal), depending on timing.
            Assert.Contains(error.StatusCode, new[] { StatusCode.Unavailable, StatusCode.Internal });
        }
    }
}
