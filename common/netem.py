"""Link faults between hosts, for network-namespace tests (this kernel has no `tc netem`).

`DelayProxy`: a userspace TCP proxy that holds every chunk for delay ± jitter in each direction,
keeping the byte order (a chunk never leaves before the one ahead of it), so it behaves like a
slow link rather than a broken one. `nft_loss_rules()`: the nftables commands that drop a share of
the packets to a peer with `numgen random`; TCP then retransmits, which shows as latency spikes.
`myolink netem proxy` runs the proxy.
"""

from __future__ import annotations

import asyncio
import contextlib
import random
import time


class DelayProxy:
    def __init__(self, listen: tuple[str, int], target: tuple[str, int], delay_ms: float,
                 jitter_ms: float = 0.0, seed: int = 0) -> None:  # fmt: skip
        self.listen, self.target = listen, target
        self.delay_s, self.jitter_s = delay_ms / 1e3, jitter_ms / 1e3
        self.rng = random.Random(seed)
        self.bytes_forwarded = 0

    async def _pipe(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        queue: asyncio.Queue[tuple[float, bytes]] = asyncio.Queue()
        last_due = 0.0

        async def deliver() -> None:
            while True:
                due, chunk = await queue.get()
                if not chunk:
                    break
                await asyncio.sleep(max(due - time.monotonic(), 0.0))
                writer.write(chunk)
                await writer.drain()
                self.bytes_forwarded += len(chunk)

        sender = asyncio.create_task(deliver())
        try:
            while chunk := await reader.read(65536):
                jitter = self.rng.uniform(-self.jitter_s, self.jitter_s) if self.jitter_s else 0.0
                last_due = max(time.monotonic() + max(self.delay_s + jitter, 0.0), last_due)  # keep order
                queue.put_nowait((last_due, chunk))
        finally:
            queue.put_nowait((0.0, b""))
            with contextlib.suppress(Exception):
                await sender
            writer.close()

    async def _client(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        try:
            up_reader, up_writer = await asyncio.open_connection(*self.target)
        except OSError:
            writer.close()
            return
        await asyncio.gather(
            self._pipe(reader, up_writer), self._pipe(up_reader, writer), return_exceptions=True
        )

    async def serve(self, stop: asyncio.Event | None = None) -> None:
        server = await asyncio.start_server(self._client, *self.listen)
        async with server:
            await (stop.wait() if stop else server.serve_forever())


def nft_loss_rules(table: str, peer_ip: str, percent: int) -> list[list[str]]:
    """nft commands (run inside the host's namespace) dropping `percent` % of packets to peer_ip."""
    return [
        ["nft", "add", "table", "inet", table],
        ["nft", "add", "chain", "inet", table, "out", "{ type filter hook output priority 0 ; }"],
        ["nft", "add", "rule", "inet", table, "out", "ip", "daddr", peer_ip, "numgen", "random", "mod", "100",
         "<", str(percent), "counter", "drop"],
    ]  # fmt: skip
