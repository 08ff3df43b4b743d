#nullable enable
using System.Runtime.CompilerServices;

// The .NET test suite (unity_client/dotnet/ProtoRes.Posing.Tests) tests the drag session's
// parts (slot, accounting, round-trip timing, reconnect loop) on their own.
[assembly: InternalsVisibleTo("ProtoRes.Posing.Tests")]
