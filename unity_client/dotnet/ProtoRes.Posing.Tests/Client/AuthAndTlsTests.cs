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
    /// <summary>Two servers for the class: one wants a token, one speaks TLS with a test CA's certificate.</summary>
    public sealed class AuthAndTlsFixture : IDisposable
    {
        public const string Token = "test-token-7f3a";

        public AuthAndTlsFixture()
        {
            Directory = Path.Combine(Path.GetTempPath(), "protores-tls-" + Guid.NewGuid().ToString("N"));
            System.IO.Directory.CreateDirectory(Directory);
            using var caKey = ECDsa.Create(ECCurve.NamedCurves.nistP256);
            var caRequest = new CertificateRequest("CN=ProtoRes test CA", caKey, HashAlgorithmName.SHA256);
            caRequest.CertificateExtensions.Add(new X509BasicConstraintsExtension(true, false, 0, true));
            caRequest.CertificateExtensions.Add(new X509KeyUsageExtension(X509KeyUsageFlags.KeyCertSign | X509KeyUsageFlags.CrlSign, true));
            caRequest.CertificateExtensions.Add(new X509SubjectKeyIdentifierExtension(caRequest.PublicKey, false));
            var now = DateTimeOffset.UtcNow;
            using var ca = caRequest.CreateSelfSigned(now.AddDays(-1), now.AddDays(30));
            Root = X509CertificateLoader.LoadCertificate(ca.RawData); // public part only

            using var serverKey = ECDsa.Create(ECCurve.NamedCurves.nistP256);
            var request = new CertificateRequest("CN=127.0.0.1", serverKey, HashAlgorithmName.SHA256);
            request.CertificateExtensions.Add(new X509BasicConstraintsExtension(false, false, 0, false));
            request.CertificateExtensions.Add(new X509KeyUsageExtension(X509KeyUsageFlags.DigitalSignature, true));
            request.CertificateExtensions.Add(new X509EnhancedKeyUsageExtension(
                new OidCollection { new Oid("1.3.6.1.5.5.7.3.1") }, false)); // server authentication
            var names = new SubjectAlternativeNameBuilder();
            names.AddIpAddress(IPAddress.Loopback);
            request.CertificateExtensions.Add(names.Build());
            request.CertificateExtensions.Add(X509AuthorityKeyIdentifierExtension.CreateFromCertificate(ca, true, false));
            using var certificate = request.Create(ca, now.AddHours(-1), now.AddDays(7), RandomNumberGenerator.GetBytes(16));
            var certPath = Path.Combine(Directory, "server.crt");
            var keyPath = Path.Combine(Directory, "server.key");
            File.WriteAllText(certPath, certificate.ExportCertificatePem() + "\n" + ca.ExportCertificatePem() + "\n");
            File.WriteAllText(keyPath, serverKey.ExportPkcs8PrivateKeyPem() + "\n");
            RootPem = ca.ExportCertificatePem();

            // Both start at once: each costs seconds of model loading.
            var tokenServer = Task.Run(() => ProtoresServer.Start(0, null,
                new Dictionary<string, string> { ["PROTORES_TOKEN"] = Token }));
            var tlsServer = Task.Run(() => ProtoresServer.Start(0, new[] { "--tls-cert", certPath, "--tls-key", keyPath }));
            TokenServer = tokenServer.GetAwaiter().GetResult();
            TlsServer = tlsServer.GetAwaiter().GetResult();
        }

        public string Directory { get; }

        public X509Certificate2 Root { get; }

        public string RootPem { get; }

        public ProtoresServer TokenServer { get; }

        public ProtoresServer TlsServer { get; }

        public void Dispose()
        {
            TokenServer.Dispose();
            TlsServer.Dispose();
            Root.Dispose();
            System.IO.Directory.Delete(Directory, true);
        }
    }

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
            Assert.Equal(StatusCode.Unavailable, error.StatusCode);
        }
    }
}
