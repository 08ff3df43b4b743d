using ProtoRes.Posing.Client;
using Xunit;

namespace ProtoRes.Posing.Tests.Client.Parts
{
    /// <summary>The drag session's state changes: Failed and Closed are final; a disposed session only closes.</summary>
    public class ConnectionStateRulesTests
    {
        [Theory]
        [InlineData(ConnectionState.Connecting, ConnectionState.Connected, false, true)]
        [InlineData(ConnectionState.Connected, ConnectionState.Reconnecting, false, true)]
        [InlineData(ConnectionState.Reconnecting, ConnectionState.Connected, false, true)]
        [InlineData(ConnectionState.Connected, ConnectionState.Closed, false, true)]
        [InlineData(ConnectionState.Connected, ConnectionState.Failed, false, true)]
        [InlineData(ConnectionState.Connected, ConnectionState.Connected, false, false)]
        [InlineData(ConnectionState.Failed, ConnectionState.Closed, false, false)]
        [InlineData(ConnectionState.Failed, ConnectionState.Connected, false, false)]
        [InlineData(ConnectionState.Closed, ConnectionState.Connected, false, false)]
        [InlineData(ConnectionState.Closed, ConnectionState.Failed, false, false)]
        [InlineData(ConnectionState.Connected, ConnectionState.Closed, true, true)]
        [InlineData(ConnectionState.Reconnecting, ConnectionState.Connected, true, false)]
        [InlineData(ConnectionState.Connecting, ConnectionState.Failed, true, false)]
        public void Moves(ConnectionState from, ConnectionState to, bool disposed, bool moves) =>
            Assert.Equal(moves, ConnectionStateRules.Moves(from, to, disposed));
    }
}
