#nullable enable
using System;
using System.Collections.Generic;
using System.Text;

namespace ProtoRes.Posing.LocalServer
{
    /// <summary>
    /// A command line split into a program and its arguments, as typed in the settings page
    /// (e.g. <c>protores serve --port 50051</c>).
    /// </summary>
    /// <remarks>
    /// Quoting rules of <see cref="Parse"/> (one set on every platform, so a command written on
    /// Windows means the same on macOS): whitespace separates arguments; <c>"..."</c> and
    /// <c>'...'</c> group text containing whitespace (the quotes are removed); inside or outside
    /// double quotes, <c>\"</c> stands for a literal double quote; every other backslash is
    /// literal, so Windows paths such as <c>C:\Python\python.exe</c> or <c>\\host\share</c> need no
    /// escaping. Inside single quotes nothing is special. No variables, globs or pipes: the
    /// program is started directly, never through a shell.
    /// </remarks>
    public sealed class LocalServerCommand
    {
        /// <summary>The default: the <c>protores</c> console script on PATH, serving the usual port.</summary>
        public const string DefaultCommandLine = "protores serve --port 50051";

        /// <summary>The program to start: a name looked up on PATH, or a path.</summary>
        public string Program { get; }

        /// <summary>The arguments, each passed to the program as one argv entry.</summary>
        public IReadOnlyList<string> Arguments { get; }

        /// <summary>Builds a command from its parts.</summary>
        public LocalServerCommand(string program, IReadOnlyList<string>? arguments = null)
        {
            if (string.IsNullOrWhiteSpace(program))
                throw new ArgumentException("the command has no program", nameof(program));
            Program = program;
            Arguments = arguments ?? Array.Empty<string>();
        }

        /// <summary>Splits a command line by the quoting rules above; throws <see cref="FormatException"/> on an unclosed quote or an empty line.</summary>
        public static LocalServerCommand Parse(string commandLine)
        {
            if (commandLine == null)
                throw new ArgumentNullException(nameof(commandLine));
            var words = new List<string>();
            var word = new StringBuilder();
            var inWord = false;
            var i = 0;
            while (i < commandLine.Length)
            {
                var c = commandLine[i];
                if (char.IsWhiteSpace(c))
                {
                    if (inWord)
                    {
                        words.Add(word.ToString());
                        word.Clear();
                        inWord = false;
                    }
                    i++;
                }
                else if (c == '\'')
                {
                    var close = commandLine.IndexOf('\'', i + 1);
                    if (close < 0)
                        throw new FormatException($"unclosed single quote at column {i + 1} of: {commandLine}");
                    word.Append(commandLine, i + 1, close - i - 1);
                    inWord = true;
                    i = close + 1;
                }
                else if (c == '"')
                {
                    var start = i;
                    i++;
                    var closed = false;
                    while (i < commandLine.Length)
                    {
                        if (commandLine[i] == '\\' && i + 1 < commandLine.Length && commandLine[i + 1] == '"')
                        {
                            word.Append('"');
                            i += 2;
                        }
                        else if (commandLine[i] == '"')
                        {
                            closed = true;
                            i++;
                            break;
                        }
                        else
                        {
                            word.Append(commandLine[i]);
                            i++;
                        }
                    }
                    if (!closed)
                        throw new FormatException($"unclosed double quote at column {start + 1} of: {commandLine}");
                    inWord = true;
                }
                else if (c == '\\' && i + 1 < commandLine.Length && commandLine[i + 1] == '"')
                {
                    word.Append('"');
                    inWord = true;
                    i += 2;
                }
                else
                {
                    word.Append(c);
                    inWord = true;
                    i++;
                }
            }
            if (inWord)
                words.Add(word.ToString());
            if (words.Count == 0)
                throw new FormatException("the command line is empty");
            return new LocalServerCommand(words[0], words.GetRange(1, words.Count - 1));
        }

        /// <summary>The command written back as one line that <see cref="Parse"/> reads to the same words.</summary>
        public override string ToString()
        {
            var text = new StringBuilder(Quote(Program));
            foreach (var argument in Arguments)
                text.Append(' ').Append(Quote(argument));
            return text.ToString();
        }

        /// <summary>
        /// The arguments joined into one <c>ProcessStartInfo.Arguments</c> string that splits back
        /// into the same words (see <see cref="ProcessArguments.Join"/>); what a runtime without
        /// <c>ProcessStartInfo.ArgumentList</c> is given.
        /// </summary>
        public string ArgumentsAsProcessString() => ProcessArguments.Join(Arguments);

        private static string Quote(string word)
        {
            if (word.Length > 0 && word.IndexOfAny(new[] { ' ', '\t', '\n', '\r', '"', '\'' }) < 0)
                return word;
            // Single-quoted runs are fully literal; a single quote itself is written as "'" between
            // them, which keeps every word (even one ending in a backslash) unambiguous.
            return "'" + word.Replace("'", "'\"'\"'") + "'";
        }
    }
}
