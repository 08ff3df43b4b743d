using System;

namespace ProtoRes.Posing.Headless
{
    /// <summary>A malformed command line (exit status 2 and the usage text).</summary>
    internal sealed class UsageException : Exception
    {
        public UsageException(string message) : base(message)
        {
        }
    }
}
