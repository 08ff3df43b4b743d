using System;
using System.Threading.Tasks;
using Grpc.Core;
using ProtoRes.Posing.Client;
using Protores.V1;
using Xunit;

namespace ProtoRes.Posing.Tests.Client
{
    /// <summary><see cref="SolveSettings"/>: every <c>SolveOptions</c> field, the one mapping to the wire, the checks.</summary>
    public class SolveSettingsTests : IClassFixture<PoseServerFixture>
    {
        private readonly PoseServerFixture _fixture;

        public SolveSettingsTests(PoseServerFixture fixture)
        {
            _fixture = fixture;
        }

        [Fact]
        public void EveryWireFieldOfSolveOptionsIsCarriedWithItsValue()
        {
            // Non-default values everywhere, so a field ToMessage forgets stays at its default.
            var settings = new SolveSettings(returnGlobal: true, refineIterations: 7, freeFeet: true);
            var message = settings.ToMessage();
            foreach (var field in SolveOptions.Descriptor.Fields.InDeclarationOrder())
            {
                var property = typeof(SolveSettings).GetProperty(field.PropertyName);
                Assert.True(property != null, $"SolveOptions.{field.Name} has no SolveSettings.{field.PropertyName}");
                Assert.Equal(property!.GetValue(settings), field.Accessor.GetValue(message));
                Assert.NotEqual(Activator.CreateInstance(property.PropertyType), property.GetValue(settings));
            }
        }

        [Fact]
        public void TheDefaultIsWhatACallWithoutSettingsSent()
        {
            // Before SolveSettings, a call without options sent { return_global: true }.
            Assert.Equal(new SolveOptions { ReturnGlobal = true }, SolveSettings.Default.ToMessage());
            Assert.Equal(SolveSettings.Default, new SolveSettings());
            Assert.Same(SolveSettings.Default, new DragSessionOptions().DefaultOptions);
            var request = PoseClient.BuildRequest(Poses.Reach(0.5), SolveSettings.Default, 3);
            Assert.Equal(new SolveOptions { ReturnGlobal = true }, request.Options);
            Assert.Equal(3ul, request.Sequence);
            Assert.Equal(3, request.Effectors.Count);
        }

        [Fact]
        public void WithMethodsChangeOneFieldOfACopy()
        {
            var start = new SolveSettings(returnGlobal: false, refineIterations: 30, freeFeet: false);
            Assert.Equal(new SolveSettings(true, 30, false), start.WithReturnGlobal(true));
            Assert.Equal(new SolveSettings(false, -1, false), start.WithRefineIterations(-1));
            Assert.Equal(new SolveSettings(false, 30, true), start.WithFreeFeet(true));
            Assert.Equal(new SolveSettings(false, 30, false), start);
            Assert.NotEqual(start, start.WithFreeFeet(true));
            Assert.Equal(start.GetHashCode(), new SolveSettings(false, 30, false).GetHashCode());
            Assert.Equal("return_global=False refine_iterations=30 free_feet=False", start.ToString());
        }

        [Theory]
        [InlineData(-2)]
        [InlineData(SolveSettings.MaxRefineIterations + 1)]
        [InlineData(int.MinValue)]
        public void RefineIterationsOutsideWhatTheServerTakesThrowNamingTheParameter(int refineIterations)
        {
            var error = Assert.Throws<ArgumentOutOfRangeException>(() => new SolveSettings(refineIterations: refineIterations));
            Assert.Equal("refineIterations", error.ParamName);
            error = Assert.Throws<ArgumentOutOfRangeException>(() => SolveSettings.Default.WithRefineIterations(refineIterations));
            Assert.Equal("refineIterations", error.ParamName);
        }

        [Fact]
        public async Task TheRefineLimitsAreTheServersOwn()
        {
            using var client = await _fixture.ConnectAsync();
            var pose = await client.SolveAsync(Poses.Reach(0.5), new SolveSettings(refineIterations: SolveSettings.MaxRefineIterations));
            Assert.InRange(pose.RefineIterations, 0, 3 * SolveSettings.MaxRefineIterations);
            foreach (var beyond in new[] { -2, SolveSettings.MaxRefineIterations + 1 })
            {
                var request = PoseClient.BuildRequest(Poses.Reach(0.5), SolveSettings.Default, 1);
                request.Options.RefineIterations = beyond;
                var error = await Assert.ThrowsAsync<RpcException>(async () => await client.Stub.SolveAsync(request));
                Assert.Equal(StatusCode.InvalidArgument, error.StatusCode);
                Assert.Contains("options.refine_iterations", error.Status.Detail);
            }
        }
    }
}
