// Field parity: every field of the wire's ServerInfo reaches PoseServerInfo, the handshake's
// domain type. Walks the generated descriptor, so a field added to the proto and dropped by
// PoseServerInfo.FromMessage fails here.
using System.Collections;
using System.Collections.Generic;
using System.Linq;
using System.Threading.Tasks;
using Google.Protobuf.Reflection;
using ProtoRes.Posing.Client;
using Protores.V1;
using Xunit;

namespace ProtoRes.Posing.Tests.Client
{
    public class PoseServerInfoTests : IClassFixture<PoseServerFixture>
    {
        private readonly PoseServerFixture _fixture;

        public PoseServerInfoTests(PoseServerFixture fixture)
        {
            _fixture = fixture;
        }

        [Fact]
        public void FromMessageCarriesEveryFieldsValue()
        {
            // Every field unlike its default, each number different from the others.
            var message = new ServerInfo();
            var next = 3;
            foreach (var field in ServerInfo.Descriptor.Fields.InDeclarationOrder())
            {
                next++;
                if (field.IsRepeated && field.FieldType == FieldType.String)
                {
                    ((IList)field.Accessor.GetValue(message)).Add("joint-" + next);
                    ((IList)field.Accessor.GetValue(message)).Add("joint-" + (next + 100));
                    continue;
                }
                object value = field.FieldType switch
                {
                    FieldType.String => "text-" + next,
                    FieldType.UInt32 => (uint)next,
                    FieldType.Int32 => next,
                    FieldType.Double => next + 0.5,
                    _ => throw new Xunit.Sdk.XunitException($"the test does not know how to fill {field.Name} ({field.FieldType}): teach it"),
                };
                field.Accessor.SetValue(message, value);
            }

            var info = PoseServerInfo.FromMessage(message);
            foreach (var field in ServerInfo.Descriptor.Fields.InDeclarationOrder())
            {
                var property = typeof(PoseServerInfo).GetProperty(field.PropertyName);
                Assert.True(property != null, $"ServerInfo.{field.Name} has no PoseServerInfo.{field.PropertyName}: it is dropped on the way to the client");
                var wire = field.Accessor.GetValue(message);
                var got = property!.GetValue(info);
                if (field.IsRepeated)
                    Assert.Equal(((IEnumerable)wire).Cast<object>(), ((IEnumerable)got!).Cast<object>());
                else
                    Assert.Equal(wire, got);
            }
        }

        [Fact]
        public void TheInfoIsACopyTheMessageCannotChange()
        {
            var message = new ServerInfo { ModelId = "a" };
            message.JointNames.Add("hip");
            var info = PoseServerInfo.FromMessage(message);
            message.ModelId = "b";
            message.JointNames[0] = "changed";
            Assert.Equal("a", info.ModelId);
            Assert.Equal(new[] { "hip" }, info.JointNames);
            Assert.False(info.JointNames is IList<string> list && !list.IsReadOnly);
        }

        [Fact]
        public async Task TheHandshakeFillsItFromTheRealServer()
        {
            using var client = await _fixture.ConnectAsync();
            var info = client.Info;
            Assert.Equal(ProtocolHandshake.ClientVersion, info.ProtocolVersion);
            Assert.Equal(ProtocolHandshake.ClientMajor, info.ProtocolMajor);
            Assert.False(string.IsNullOrEmpty(info.ServerVersion));
            Assert.False(string.IsNullOrEmpty(info.Architecture));
            Assert.Equal(19u, info.NumJoints);
            Assert.Equal(client.Skeleton.JointNames, info.JointNames);
            Assert.Equal(64u, info.MaxEffectors);
            Assert.True(info.MaxRequestBytes > 0);
            Assert.Contains(info.Device, new[] { "cpu", "cuda" });
            Assert.Equal($"{info.ProtocolVersion} server {info.ServerVersion} model {info.ModelId} on {info.Device}", info.ToString());
        }
    }
}
