using System;

namespace ProtoRes.Posing.Headless
{
    /// <summary>An effector file that cannot be read; the message names the file and the field.</summary>
    internal sealed class EffectorFileException : Exception
    {
        public EffectorFileException(string message) : base(message)
        {
        }
    }
}
