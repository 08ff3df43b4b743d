using System;
using ProtoRes.Posing.Kinematics;
using Xunit;

namespace ProtoRes.Posing.Tests.Kinematics
{
    /// <summary>The slider curve is training's <c>tolerance_from_lambda</c> (σ = 0.1·λ¹³).</summary>
    public class ToleranceCurveTests
    {
        [Theory]
        [InlineData(0.0, 0.0)]
        [InlineData(0.25, 1.4901161193847656e-09)] // 0.1 / 4^13
        [InlineData(0.5, 1.220703125e-05)]         // 0.1 / 2^13
        [InlineData(0.8, 0.005497558138880001)]    // 0.1 · 0.8^13
        [InlineData(0.9, 0.025418658283290014)]    // 0.1 · 0.9^13
        [InlineData(1.0, 0.1)]
        public void MatchesTheTrainingFormula(double lambda, double expected)
        {
            var sigma = ToleranceCurve.ToleranceFromSlider((float)lambda);
            Assert.True(Math.Abs(sigma - expected) <= 1e-6 * expected + 1e-12, $"σ({lambda}) = {sigma}, want {expected}");
            Assert.Equal(0.1 * Math.Pow(lambda, 13), sigma, 7);
        }

        [Fact]
        public void TheInverseRoundTrips()
        {
            for (var i = 0; i <= 100; i++)
            {
                var lambda = i / 100f;
                var back = ToleranceCurve.SliderFromTolerance(ToleranceCurve.ToleranceFromSlider(lambda));
                Assert.True(Math.Abs(back - lambda) < 1e-5f, $"λ {lambda} → σ → λ {back}");
            }
            foreach (var sigma in new[] { 0f, 1e-6f, 1e-3f, 0.01f, 0.05f, 0.1f })
            {
                var back = ToleranceCurve.ToleranceFromSlider(ToleranceCurve.SliderFromTolerance(sigma));
                Assert.True(Math.Abs(back - sigma) <= 1e-5f * sigma + 1e-12f, $"σ {sigma} → λ → σ {back}");
            }
        }

        [Fact]
        public void OutOfRangeValuesAreClampedAndNaNIsRejected()
        {
            Assert.Equal(0f, ToleranceCurve.ToleranceFromSlider(-0.5f));
            Assert.Equal(0.1f, ToleranceCurve.ToleranceFromSlider(3f), 6);
            Assert.Equal(0f, ToleranceCurve.SliderFromTolerance(-1f));
            Assert.Equal(1f, ToleranceCurve.SliderFromTolerance(5f));
            Assert.Equal(0.1f, ToleranceCurve.ToleranceFromSlider(float.PositiveInfinity), 6);
            Assert.Throws<ArgumentException>(() => ToleranceCurve.ToleranceFromSlider(float.NaN));
            Assert.Throws<ArgumentException>(() => ToleranceCurve.SliderFromTolerance(float.NaN));
        }
    }
}
