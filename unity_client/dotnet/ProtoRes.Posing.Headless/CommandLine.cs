using System;
using System.Collections.Generic;
using System.Globalization;

namespace ProtoRes.Posing.Headless
{
    /// <summary>
    /// "--name value" options and "--flag" switches after the command word. Every option a
    /// command reads is removed as it is read, so <see cref="RejectUnknown"/> can name typos.
    /// </summary>
    internal sealed class CommandLine
    {
        private static readonly HashSet<string> Switches = new HashSet<string>(StringComparer.Ordinal) { "json" };
        private readonly Dictionary<string, string> _values;

        private CommandLine(Dictionary<string, string> values)
        {
            _values = values;
        }

        public static CommandLine Parse(string[] args, int start)
        {
            var values = new Dictionary<string, string>(StringComparer.Ordinal);
            for (var i = start; i < args.Length; i++)
            {
                var arg = args[i];
                if (!arg.StartsWith("--", StringComparison.Ordinal) || arg.Length == 2)
                    throw new UsageException($"unexpected argument '{arg}'");
                var name = arg.Substring(2);
                if (Switches.Contains(name))
                {
                    values[name] = "true";
                    continue;
                }
                if (i + 1 >= args.Length)
                    throw new UsageException($"--{name} needs a value");
                values[name] = args[++i];
            }
            return new CommandLine(values);
        }

        public string Text(string name, string? fallback = null)
        {
            if (_values.TryGetValue(name, out var value))
            {
                _values.Remove(name);
                return value;
            }
            return fallback ?? throw new UsageException($"--{name} is required");
        }

        public double Number(string name, double fallback)
        {
            if (!_values.ContainsKey(name))
                return fallback;
            var text = Text(name);
            if (!double.TryParse(text, NumberStyles.Float, CultureInfo.InvariantCulture, out var value) ||
                double.IsNaN(value) || double.IsInfinity(value))
                throw new UsageException($"--{name} {text}: not a number");
            return value;
        }

        public int Integer(string name, int fallback)
        {
            if (!_values.ContainsKey(name))
                return fallback;
            var text = Text(name);
            if (!int.TryParse(text, NumberStyles.Integer, CultureInfo.InvariantCulture, out var value))
                throw new UsageException($"--{name} {text}: not an integer");
            return value;
        }

        public bool Flag(string name) => _values.Remove(name);

        public void RejectUnknown()
        {
            foreach (var name in _values.Keys)
                throw new UsageException($"unknown option --{name}");
        }
    }
}
