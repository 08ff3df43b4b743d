#nullable enable
using System;
using System.Collections.Generic;
using System.Diagnostics;
using System.Reflection;
using System.Text;

namespace ProtoRes.Posing.LocalServer
{
    /// <summary>
    /// Hands an argv to a <see cref="ProcessStartInfo"/> on every runtime Unity may run: through
    /// <c>ProcessStartInfo.ArgumentList</c> where the runtime has it, else as one
    /// <see cref="ProcessStartInfo.Arguments"/> string that splits back into the same words.
    /// </summary>
    /// <remarks>
    /// <c>ArgumentList</c> is reached by reflection, never by name: under Unity's ".NET Framework"
    /// API compatibility level the property may be missing from the assemblies the package is
    /// compiled against, and a direct use would then not even compile.
    /// The string follows the Windows command-line rules (those of <c>CommandLineToArgvW</c> and the
    /// MSVC runtime, which .NET also applies on macOS and Linux): an argument that is empty or holds
    /// anything but letters, digits and <c>_-+=.,/:@%</c> goes in double quotes; inside them a
    /// quote is written <c>\"</c>, and the backslashes right before a quote (or the closing quote)
    /// are doubled; every other backslash is literal. Quoting more than Windows needs keeps the
    /// string right for Mono on macOS/Linux too, which splits it by shell-like rules, except for
    /// two or more backslashes in a row that are not followed by a quote (Mono there reads
    /// <c>\\</c> as one backslash).
    /// </remarks>
    public static class ProcessArguments
    {
        private static readonly PropertyInfo? ArgumentListProperty =
            typeof(ProcessStartInfo).GetProperty("ArgumentList", BindingFlags.Public | BindingFlags.Instance);

        /// <summary>Whether this runtime's <see cref="ProcessStartInfo"/> has <c>ArgumentList</c>.</summary>
        public static bool RuntimeHasArgumentList => ArgumentListProperty != null;

        /// <summary>
        /// Sets <paramref name="arguments"/> on <paramref name="start"/>: into <c>ArgumentList</c> when
        /// the runtime has it (returns true), else as <see cref="Join"/> into <c>Arguments</c> (returns false).
        /// </summary>
        public static bool Apply(ProcessStartInfo start, IReadOnlyList<string> arguments)
        {
            if (start == null)
                throw new ArgumentNullException(nameof(start));
            if (arguments == null)
                throw new ArgumentNullException(nameof(arguments));
            if (ArgumentListProperty?.GetValue(start) is ICollection<string> list)
            {
                foreach (var argument in arguments)
                    list.Add(argument);
                return true;
            }
            start.Arguments = Join(arguments);
            return false;
        }

        /// <summary>The arguments as one command-line string by the rules in the remarks.</summary>
        public static string Join(IReadOnlyList<string> arguments)
        {
            if (arguments == null)
                throw new ArgumentNullException(nameof(arguments));
            var text = new StringBuilder();
            foreach (var argument in arguments)
            {
                if (argument == null)
                    throw new ArgumentException("an argument is null", nameof(arguments));
                if (text.Length > 0)
                    text.Append(' ');
                Append(text, argument);
            }
            return text.ToString();
        }

        private static void Append(StringBuilder text, string argument)
        {
            if (IsPlain(argument))
            {
                text.Append(argument);
                return;
            }
            text.Append('"');
            var backslashes = 0;
            foreach (var c in argument)
            {
                if (c == '\\')
                {
                    backslashes++;
                    continue;
                }
                // Backslashes before a quote escape; elsewhere they are literal.
                text.Append('\\', c == '"' ? 2 * backslashes + 1 : backslashes);
                text.Append(c);
                backslashes = 0;
            }
            // Before the closing quote they must be doubled.
            text.Append('\\', 2 * backslashes);
            text.Append('"');
        }

        private static bool IsPlain(string argument)
        {
            if (argument.Length == 0)
                return false;
            foreach (var c in argument)
            {
                var plain = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9')
                            || c == '_' || c == '-' || c == '+' || c == '=' || c == '.' || c == ',' || c == '/'
                            || c == ':' || c == '@' || c == '%';
                if (!plain)
                    return false;
            }
            return true;
        }
    }
}
