using System;
using System.IO;
using System.Linq;
using System.Xml.Linq;
using ProtoRes.Posing.Builds;
using Xunit;

namespace ProtoRes.Posing.Tests.Builds
{
    /// <summary>The link.xml the editor's linker callback hands to IL2CPP builds.</summary>
    public class PlayerLinkXmlTests
    {
        private static XElement Linker() => XDocument.Parse(PlayerLinkXml.Text()).Root!;

        private static XElement Assembly(string name) =>
            Linker().Elements("assembly").Single(a => (string?)a.Attribute("fullname") == name);

        [Fact]
        public void TheRootIsTheLinkerElement()
        {
            Assert.Equal("linker", Linker().Name.LocalName);
            Assert.All(Linker().Elements(), e => Assert.Equal("assembly", e.Name.LocalName));
        }

        [Theory]
        [InlineData("Google.Protobuf")]
        [InlineData("Grpc.Core.Api")]
        [InlineData("Grpc.Net.Client")]
        [InlineData("Grpc.Net.Common")]
        [InlineData("ProtoRes.Posing.Core")]
        [InlineData("ProtoRes.Posing")]
        public void KeepsTheAssemblyWhole(string name)
        {
            Assert.Equal("all", (string?)Assembly(name).Attribute("preserve"));
            Assert.Null(Assembly(name).Attribute("ignoreIfMissing"));
        }

        [Fact]
        public void KeepsTheCoresOwnAssemblyByItsRealName()
        {
            Assert.Contains(typeof(PlayerLinkXml).Assembly.GetName().Name, PlayerLinkXml.PreservedAssemblies);
            Assert.Contains(typeof(Google.Protobuf.IMessage).Assembly.GetName().Name, PlayerLinkXml.PreservedAssemblies);
            Assert.Contains(typeof(Grpc.Net.Client.GrpcChannel).Assembly.GetName().Name, PlayerLinkXml.PreservedAssemblies);
            Assert.Contains(typeof(Grpc.Core.CallInvoker).Assembly.GetName().Name, PlayerLinkXml.PreservedAssemblies);
        }

        [Fact]
        public void KeepsTheHttpHandlerTypeTheReflectionPathCreates()
        {
            var yahh = Assembly("Cysharp.Net.Http.YetAnotherHttpHandler");
            // Optional at build time: the linker must not fail a build without it.
            Assert.Equal("1", (string?)yahh.Attribute("ignoreIfMissing"));
            var type = yahh.Elements("type").Single();
            Assert.Equal("Cysharp.Net.Http.YetAnotherHttpHandler", (string?)type.Attribute("fullname"));
            Assert.Equal("all", (string?)type.Attribute("preserve"));
        }

        [Fact]
        public void TheHandlerNameMatchesTheOneTheRuntimeLooksUp()
        {
            // Runtime/Unity/PosingHttpHandlers.cs names the type as "Type, Assembly" for Type.GetType.
            var source = File.ReadAllText(Support.RepositoryPaths.Get(
                "unity_client", "com.protores.posing", "Runtime", "Unity", "PosingHttpHandlers.cs"));
            Assert.Contains($"\"{PlayerLinkXml.YetAnotherHttpHandlerType}, {PlayerLinkXml.YetAnotherHttpHandlerAssembly}\"", source);
        }

        [Fact]
        public void WriteToCreatesTheFolderAndReturnsTheAbsolutePathOfTheText()
        {
            var folder = Path.Combine(Path.GetTempPath(), "protores-linkxml-" + Guid.NewGuid().ToString("N"), "Library", "ProtoRes.Posing");
            try
            {
                var path = PlayerLinkXml.WriteTo(folder);
                Assert.True(Path.IsPathRooted(path));
                Assert.Equal(Path.Combine(Path.GetFullPath(folder), "link.xml"), path);
                Assert.Equal(PlayerLinkXml.Text(), File.ReadAllText(path));
                // A second build overwrites it in place.
                Assert.Equal(path, PlayerLinkXml.WriteTo(folder));
            }
            finally
            {
                Directory.Delete(Path.GetDirectoryName(Path.GetDirectoryName(folder))!, recursive: true);
            }
        }

        [Fact]
        public void ThePackageShipsNoLinkXmlUnityWouldIgnore()
        {
            var package = Support.RepositoryPaths.Get("unity_client", "com.protores.posing");
            Assert.Empty(Directory.GetFiles(package, "link.xml", SearchOption.AllDirectories));
        }
    }
}
