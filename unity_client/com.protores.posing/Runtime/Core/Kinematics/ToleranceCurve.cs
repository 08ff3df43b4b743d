#nullable enable
using System;

namespace ProtoRes.Posing.Kinematics
{
    /// <summary>
    /// The looseness slider's curve, the one the model was trained with
    /// (<c>tolerance_from_lambda</c> in <c>training/protores_training/sampling.py</c>):
    /// <c>σ = 0.1 · λ¹³</c>, λ ∈ [0, 1], 0 = strict. σ is the effector noise std the model
    /// was trained with: metres for positions and look-at (training adds the look-at noise to
    /// the target point), radians for rotations (per Euler angle). The steep power keeps most
    /// of the slider nearly strict, as most training effectors were.
    /// </summary>
    public static class ToleranceCurve
    {
        /// <summary>σ at λ = 1 (the training's <c>sigma_max</c>).</summary>
        public const float MaxTolerance = 0.1f;

        /// <summary>The curve's power (the training's <c>eta</c>).</summary>
        public const float Exponent = 13f;

        /// <summary>
        /// The tolerance for a slider value: <c>0.1 · λ¹³</c>. λ outside [0, 1] is clamped;
        /// NaN is rejected.
        /// </summary>
        public static float ToleranceFromSlider(float lambda)
        {
            if (float.IsNaN(lambda))
                throw new ArgumentException("looseness slider value is NaN", nameof(lambda));
            var clamped = Math.Min(1.0, Math.Max(0.0, lambda));
            return (float)(MaxTolerance * Math.Pow(clamped, Exponent));
        }

        /// <summary>
        /// The slider value that shows a tolerance: <c>λ = (σ / 0.1)^(1/13)</c>. σ outside
        /// [0, 0.1] is clamped (so any tolerance a server or file gives can be displayed);
        /// NaN is rejected.
        /// </summary>
        public static float SliderFromTolerance(float tolerance)
        {
            if (float.IsNaN(tolerance))
                throw new ArgumentException("tolerance is NaN", nameof(tolerance));
            var clamped = Math.Min((double)MaxTolerance, Math.Max(0.0, tolerance));
            return (float)Math.Pow(clamped / MaxTolerance, 1.0 / Exponent);
        }
    }
}
