using System;
using ProtoRes.Posing.LocalServer;
using Xunit;

namespace ProtoRes.Posing.Tests.LocalServer
{
    /// <summary>The command line the settings page stores splits into the argv the program gets.</summary>
    public class LocalServerCommandTests
    {
        [Fact]
        public void DefaultSplitsIntoProgramAndArguments()
        {
            var command = LocalServerCommand.Parse(LocalServerCommand.DefaultCommandLine);
            Assert.Equal("protores", command.Program);
            Assert.Equal(new[] { "serve", "--port", "50051" }, command.Arguments);
        }

        [Theory]
        [InlineData("a  b\tc", new[] { "a", "b", "c" })]
        [InlineData("  py \"my dir/x.py\" 'it''s'", new[] { "py", "my dir/x.py", "its" })]
        [InlineData(@"C:\Python\python.exe -m protores.cli", new[] { @"C:\Python\python.exe", "-m", "protores.cli" })]
        [InlineData(@"\\host\share\p.exe", new[] { @"\\host\share\p.exe" })]
        [InlineData("p \"say \\\"hi\\\"\" '\\\"' a\\\"b", new[] { "p", "say \"hi\"", "\\\"", "a\"b" })]
        [InlineData("p \"\" ''", new[] { "p", "", "" })]
        [InlineData("p pre\"fix me\"post", new[] { "p", "prefix mepost" })]
        public void QuotingRules(string line, string[] words)
        {
            var command = LocalServerCommand.Parse(line);
            Assert.Equal(words[0], command.Program);
            Assert.Equal(words[1..], command.Arguments);
        }

        [Theory]
        [InlineData("p 'open")]
        [InlineData("p \"open")]
        [InlineData("p \"ends in escaped quote\\\"")]
        [InlineData("   ")]
        [InlineData("")]
        public void BadLinesAreRefused(string line)
        {
            Assert.Throws<FormatException>(() => LocalServerCommand.Parse(line));
        }

        [Fact]
        public void ToStringParsesBackToTheSameWords()
        {
            var words = new[] { "", " ", "a b", "it's", "\"", "'", "\\", "ends\\", "\\\"", "x\"'y'\"z", "C:\\dir\\", "tab\there", "plain" };
            var command = new LocalServerCommand("my program", words);
            var again = LocalServerCommand.Parse(command.ToString());
            Assert.Equal("my program", again.Program);
            Assert.Equal(words, again.Arguments);
        }
    }
}
