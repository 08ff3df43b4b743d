#nullable enable
using System;

namespace ProtoRes.Posing
{
    /// <summary>
    /// The root of every exception this package throws, so a caller can catch the package's
    /// failures in one clause and still tell them apart from bugs (<see cref="ArgumentException"/>,
    /// <see cref="InvalidOperationException"/> and the like stay the BCL's own).
    /// </summary>
    public abstract class ProtoResException : Exception
    {
        /// <summary>Builds the exception with its message and the failure that caused it, if any.</summary>
        protected ProtoResException(string message, Exception? innerException = null)
            : base(message, innerException)
        {
        }
    }
}
