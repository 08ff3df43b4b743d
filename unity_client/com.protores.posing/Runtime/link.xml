<!-- IL2CPP players: managed code stripping must keep the NuGet assemblies the core uses
     (protobuf parsers and descriptors, gRPC marshallers and call invokers are reached in
     ways the linker's static analysis can miss). Editor and Mono builds ignore this file.
     Unity's linker is reported to read link.xml only under Assets/ and in embedded
     packages (Packages/<name>/), not in git or registry installs: if a player build
     strips them, copy this file into Assets/ (see Documentation~/index.md). -->
<linker>
  <assembly fullname="Google.Protobuf" preserve="all" />
  <assembly fullname="Grpc.Core.Api" preserve="all" />
  <assembly fullname="Grpc.Net.Client" preserve="all" />
  <assembly fullname="Grpc.Net.Common" preserve="all" />
  <assembly fullname="ProtoRes.Posing.Core" preserve="all" />
</linker>
