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
        /// <summary>The token the token server wants.</summary>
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
}
