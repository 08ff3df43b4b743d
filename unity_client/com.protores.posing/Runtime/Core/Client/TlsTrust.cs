#nullable enable
using System;
using System.Net.Security;
using System.Security.Cryptography.X509Certificates;
using System.Text;

namespace ProtoRes.Posing.Client
{
    /// <summary>
    /// Trusting a server certificate issued by one custom root (a self-made CA, or the
    /// server's self-signed certificate) with <c>SocketsHttpHandler</c>. The system's
    /// roots are not consulted: the chain must end in exactly that root. (netstandard2.1
    /// has no <c>X509ChainTrustMode.CustomRootTrust</c>, so the chain is built with the root
    /// as an extra certificate and its end compared byte for byte.) YetAnotherHttpHandler
    /// takes the root's PEM in its own <c>RootCertificates</c> setting instead.
    /// </summary>
    public static class TlsTrust
    {
        /// <summary>
        /// A callback for <c>SocketsHttpHandler.SslOptions.RemoteCertificateValidationCallback</c>
        /// that accepts a certificate only if its chain ends in <paramref name="root"/>, it is
        /// valid now, and its name matches the host (a name mismatch is never forgiven).
        /// </summary>
        public static RemoteCertificateValidationCallback CreateValidationCallback(X509Certificate2 root)
        {
            if (root == null)
                throw new ArgumentNullException(nameof(root));
            var rootBytes = root.RawData;
            return (sender, certificate, chain, errors) =>
                IsTrusted(certificate, chain, errors, root, rootBytes);
        }

        /// <summary>Reads the first certificate of a PEM text (<c>-----BEGIN CERTIFICATE-----</c>).</summary>
        public static X509Certificate2 CertificateFromPem(string pem)
        {
            const string begin = "-----BEGIN CERTIFICATE-----";
            const string end = "-----END CERTIFICATE-----";
            var start = pem.IndexOf(begin, StringComparison.Ordinal);
            var stop = start < 0 ? -1 : pem.IndexOf(end, start, StringComparison.Ordinal);
            if (start < 0 || stop < 0)
                throw new FormatException("no PEM certificate (-----BEGIN CERTIFICATE-----) in the text");
            var body = new StringBuilder();
            foreach (var c in pem.Substring(start + begin.Length, stop - start - begin.Length))
                if (!char.IsWhiteSpace(c))
                    body.Append(c);
            return new X509Certificate2(Convert.FromBase64String(body.ToString()));
        }

        private static bool IsTrusted(System.Security.Cryptography.X509Certificates.X509Certificate? certificate,
            X509Chain? presented, SslPolicyErrors errors, X509Certificate2 root, byte[] rootBytes)
        {
            if (certificate == null)
                return false;
            // Only an untrusted chain may be fixed here; a missing certificate or a wrong name may not.
            if ((errors & ~SslPolicyErrors.RemoteCertificateChainErrors) != SslPolicyErrors.None)
                return false;
            using (var leaf = new X509Certificate2(certificate))
            using (var chain = new X509Chain())
            {
                chain.ChainPolicy.RevocationMode = X509RevocationMode.NoCheck;
                chain.ChainPolicy.VerificationFlags = X509VerificationFlags.AllowUnknownCertificateAuthority;
                chain.ChainPolicy.ExtraStore.Add(root);
                if (presented != null)
                    foreach (var element in presented.ChainElements)
                        chain.ChainPolicy.ExtraStore.Add(element.Certificate);
                if (!chain.Build(leaf))
                    return false;
                foreach (var status in chain.ChainStatus)
                    if (status.Status != X509ChainStatusFlags.NoError && status.Status != X509ChainStatusFlags.UntrustedRoot)
                        return false;
                var elements = chain.ChainElements;
                if (elements.Count == 0)
                    return false;
                var end = elements[elements.Count - 1].Certificate;
                return SameBytes(end.RawData, rootBytes);
            }
        }

        private static bool SameBytes(byte[] a, byte[] b)
        {
            if (a.Length != b.Length)
                return false;
            for (var i = 0; i < a.Length; i++)
                if (a[i] != b[i])
                    return false;
            return true;
        }
    }
}
