"""Generated protobuf/gRPC code for protores.v1 (see scripts/generate_proto.sh)."""
