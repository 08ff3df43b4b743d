#nullable enable
using System;
using ProtoRes.Posing.LocalServer;

namespace ProtoRes.Posing.Editing
{
    /// <summary>
    /// The settings page's verdicts on what was typed (address, local-server command), taken at
    /// Layout (see <see cref="LayoutSnapshot{T}"/>): a delayed text field commits its value in a
    /// key event, and a message box appearing in that same event would add a control its Layout
    /// did not have.
    /// </summary>
    public sealed class SettingsPageChecks
    {
        private SettingsPageChecks(string? addressError, string? addressWarning, string? commandError)
        {
            AddressError = addressError;
            AddressWarning = addressWarning;
            CommandError = commandError;
        }

        /// <summary>Why the address is no server address, or null.</summary>
        public string? AddressError { get; }

        /// <summary>A warning about a valid address (localhost may resolve to ::1), or null.</summary>
        public string? AddressWarning { get; }

        /// <summary>Why the command line does not parse, or null.</summary>
        public string? CommandError { get; }

        /// <summary>
        /// Checks <paramref name="address"/> with <paramref name="parseAddress"/> (which throws
        /// <see cref="FormatException"/> on a bad one) and <paramref name="commandLine"/> with
        /// <see cref="LocalServerCommand.Parse"/>.
        /// </summary>
        public static SettingsPageChecks Capture(string address, Func<string, Uri> parseAddress, string commandLine)
        {
            if (parseAddress == null)
                throw new ArgumentNullException(nameof(parseAddress));
            string? addressError = null, addressWarning = null, commandError = null;
            try
            {
                if (parseAddress(address ?? "").Host == "localhost")
                    addressWarning = "Use 127.0.0.1 rather than localhost: localhost may resolve to ::1, and the server binds IPv4 loopback.";
            }
            catch (FormatException error)
            {
                addressError = error.Message;
            }
            try
            {
                LocalServerCommand.Parse(commandLine ?? "");
            }
            catch (FormatException error)
            {
                commandError = error.Message;
            }
            return new SettingsPageChecks(addressError, addressWarning, commandError);
        }
    }
}
