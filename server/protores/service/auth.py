"""The token check: a gRPC server interceptor that wants ``authorization: Bearer TOKEN``."""
from __future__ import annotations

import hmac

import grpc
import grpc.aio

__all__ = ["TokenInterceptor"]


class TokenInterceptor(grpc.aio.ServerInterceptor):
    """Requires metadata ``authorization: Bearer TOKEN``; else ``UNAUTHENTICATED``.

    The health service stays open so load balancers can probe without the token.
    """

    def __init__(self, token: str):
        self._expected = token.encode()

    def _allowed(self, metadata) -> bool:
        for key, value in metadata or ():
            if key == "authorization":
                given = value.encode() if isinstance(value, str) else value
                # RFC 7235: the scheme is case-insensitive ("bearer" too); the token is not.
                scheme, _, credentials = given.strip().partition(b" ")
                return scheme.lower() == b"bearer" and hmac.compare_digest(credentials.strip(), self._expected)
        return False

    async def intercept_service(self, continuation, handler_call_details):
        handler = await continuation(handler_call_details)
        if handler is None or handler_call_details.method.startswith("/grpc.health.v1.Health/"):
            return handler
        if self._allowed(handler_call_details.invocation_metadata):
            return handler

        async def deny(request, context):
            await context.abort(grpc.StatusCode.UNAUTHENTICATED, "missing or wrong token "
                                "(send metadata 'authorization: Bearer TOKEN')")

        kwargs = {"request_deserializer": handler.request_deserializer,
                  "response_serializer": handler.response_serializer}
        if handler.request_streaming and handler.response_streaming:
            return grpc.stream_stream_rpc_method_handler(deny, **kwargs)
        if handler.request_streaming:
            return grpc.stream_unary_rpc_method_handler(deny, **kwargs)
        if handler.response_streaming:
            return grpc.unary_stream_rpc_method_handler(deny, **kwargs)
        return grpc.unary_unary_rpc_method_handler(deny, **kwargs)
