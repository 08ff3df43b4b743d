// Compile check only: declarations written from Unity's public docs; never shipped; proves nothing about Unity's real signatures or behaviour.
// (Only the members the ProtoRes Unity layer uses; every body throws.)
#pragma warning disable CS0067, CS0660, CS0661, CS8618, CS1591
// (This one is written from YetAnotherHttpHandler's README, not Unity's docs.)
using System;
using System.Net.Http;
using System.Threading;
using System.Threading.Tasks;

namespace Cysharp.Net.Http
{
    public class YetAnotherHttpHandler : HttpMessageHandler
    {
        public bool Http2Only { get => throw new NotImplementedException("compile-check stub"); set => throw new NotImplementedException("compile-check stub"); }
        protected override Task<HttpResponseMessage> SendAsync(HttpRequestMessage request, CancellationToken cancellationToken) =>
            throw new NotImplementedException("compile-check stub");
    }
}
