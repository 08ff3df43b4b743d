using System;
using System.Diagnostics;
using System.Linq;
using System.Text;
using System.Text.Json;
using ProtoRes.Posing.LocalServer;
using ProtoRes.Posing.Tests.Support;
using Xunit;

namespace ProtoRes.Posing.Tests.LocalServer
{
    /// <summary>
    /// U2: the argv reaches the program on a runtime without <c>ProcessStartInfo.ArgumentList</c>:
    /// the one-string fallback, by the Windows command-line rules, splits back into the same words.
    /// </summary>
    public class ProcessArgumentsTests
    {
        [Theory]
        [InlineData(new[] { "serve", "--port", "50051" }, "serve --port 50051")]
        [InlineData(new[] { "a b" }, "\"a b\"")]
        [InlineData(new[] { "" }, "\"\"")]
        [InlineData(new[] { "q\"uote" }, "\"q\\\"uote\"")]
        [InlineData(new[] { "ends\\" }, "\"ends\\\\\"")]
        [InlineData(new[] { "C:\\dir\\x.pt" }, "\"C:\\dir\\x.pt\"")]
        [InlineData(new[] { "\\\"" }, "\"\\\\\\\"\"")]
        [InlineData(new[] { "it's", "#x", "$HOME" }, "\"it's\" \"#x\" \"$HOME\"")]
        [InlineData(new[] { "tab\there", "two  spaces" }, "\"tab\there\" \"two  spaces\"")]
        [InlineData(new[] { "a\\\\b" }, "\"a\\\\b\"")] // backslashes not before a quote stay as they are
        public void JoinQuotesByTheWindowsRules(string[] words, string expected)
        {
            Assert.Equal(expected, ProcessArguments.Join(words));
        }

        [Fact]
        public void TheCommandsFallbackStringIsTheJoin()
        {
            var command = new LocalServerCommand("p", new[] { "a b", "c" });
            Assert.Equal("\"a b\" c", command.ArgumentsAsProcessString());
        }

        // .NET splits ProcessStartInfo.Arguments by the Windows rules on every OS, so a real child
        // process is the reference splitter here.
        private static string[] ArgvOf(ProcessStartInfo start)
        {
            start.RedirectStandardOutput = true;
            start.UseShellExecute = false;
            using var process = Process.Start(start)!;
            var output = process.StandardOutput.ReadToEnd();
            Assert.True(process.WaitForExit(60_000));
            return JsonSerializer.Deserialize<string[]>(output)!;
        }

        // After `-c CODE` every word goes to sys.argv[1:] untouched.
        private static readonly string[] Script = { "-c", "import sys, json; print(json.dumps(sys.argv[1:]))" };

        [Fact]
        public void ManyAwkwardWordsSplitBackExactlyThroughTheString()
        {
            var random = new Random(17);
            const string alphabet = "ab \t\"\\'#$;*~%éx";
            var words = Enumerable.Range(0, 300).Select(i =>
            {
                var word = new StringBuilder();
                var length = random.Next(0, 9);
                for (var k = 0; k < length; k++)
                    word.Append(alphabet[random.Next(alphabet.Length)]);
                return word.ToString();
            }).ToArray();
            var start = new ProcessStartInfo(ProtoresServer.Python, ProcessArguments.Join(Script.Concat(words).ToArray()));
            Assert.Equal(words, ArgvOf(start));
        }

        [Fact]
        public void ApplyUsesArgumentListWhereTheRuntimeHasIt()
        {
            Assert.True(ProcessArguments.RuntimeHasArgumentList); // .NET has it; Unity's .NET Framework level may not
            var words = new[] { "a b", "", "q\"", "x\\" };
            var start = new ProcessStartInfo(ProtoresServer.Python);
            Assert.True(ProcessArguments.Apply(start, Script.Concat(words).ToArray()));
            Assert.Equal(Script.Length + words.Length, start.ArgumentList.Count);
            Assert.Equal("", start.Arguments);
            Assert.Equal(words, ArgvOf(start));
        }
    }
}
