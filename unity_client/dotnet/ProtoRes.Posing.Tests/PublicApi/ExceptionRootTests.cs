using System;
using System.Linq;
using ProtoRes.Posing.Client;
using Xunit;

namespace ProtoRes.Posing.Tests.PublicApi
{
    /// <summary>Every exception the core exposes derives from <see cref="ProtoResException"/>.</summary>
    public class ExceptionRootTests
    {
        [Fact]
        public void EveryPublicExceptionOfTheCoreDerivesFromProtoResException()
        {
            var exceptions = typeof(PoseClient).Assembly.GetExportedTypes()
                .Where(type => typeof(Exception).IsAssignableFrom(type) && type != typeof(ProtoResException))
                .ToList();
            Assert.NotEmpty(exceptions);
            var strays = exceptions.Where(type => !typeof(ProtoResException).IsAssignableFrom(type))
                .Select(type => type.FullName).ToList();
            Assert.True(strays.Count == 0, "derive these from ProtoResException: " + string.Join(", ", strays));
        }

        [Fact]
        public void TheKnownExceptionsAreAmongThem()
        {
            Assert.True(typeof(ProtoResException).IsAssignableFrom(typeof(PoseServiceException)));
            Assert.True(typeof(ProtoResException).IsAssignableFrom(typeof(ProtocolMismatchException)));
            Assert.True(typeof(ProtoResException).IsAssignableFrom(typeof(ProtoRes.Posing.LocalServer.LocalServerException)));
            Assert.True(typeof(ProtoResException).IsAbstract);
        }
    }
}
