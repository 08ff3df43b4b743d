#!/usr/bin/env bash
# Rewrites the core's PublicAPI baseline (ProtoRes.Posing.Core/PublicAPI.Shipped.txt) from the
# code as it is now, with the PublicApiAnalyzers' own code fix (RS0016) run by `dotnet format`.
# Run it after a deliberate change of the public surface, then review the diff of the .txt files:
#
#     unity_client/dotnet/update-public-api.sh
#
# Everything public lands in PublicAPI.Shipped.txt (the package has not been released; the
# baseline is simply "the surface as reviewed"); PublicAPI.Unshipped.txt is left empty.
set -euo pipefail
cd "$(dirname "$0")/ProtoRes.Posing.Core"
shipped=PublicAPI.Shipped.txt
unshipped=PublicAPI.Unshipped.txt
printf '#nullable enable\n' > "$shipped"
printf '#nullable enable\n' > "$unshipped"
dotnet restore ProtoRes.Posing.Core.csproj -v q
# The code fix writes every undeclared public symbol into the Unshipped file.
dotnet format analyzers ProtoRes.Posing.Core.csproj --diagnostics RS0016 --severity info -v q
{ printf '#nullable enable\n'; tail -n +2 "$unshipped" | LC_ALL=C sort -u; } > "$shipped"
printf '#nullable enable\n' > "$unshipped"
echo "$(($(wc -l < "$shipped") - 1)) public API lines in $PWD/$shipped"
