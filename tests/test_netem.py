"""The userspace delay proxy: each direction held for delay ± jitter, bytes kept in order."""

from __future__ import annotations

import asyncio
import time

from common.netem import DelayProxy, nft_loss_rules
from common.supervisor import free_loopback_port


def test_proxy_delays_both_directions_and_keeps_order():
    async def main() -> tuple[float, bytes]:
        async def echo(reader, writer):
            while data := await reader.read(1024):
                writer.write(data)
                await writer.drain()
            writer.close()

        server = await asyncio.start_server(echo, "127.0.0.1", 0)
        target = server.sockets[0].getsockname()[:2]
        port = free_loopback_port()
        stop = asyncio.Event()
        proxy = DelayProxy(("127.0.0.1", port), target, delay_ms=30, jitter_ms=10, seed=1)
        task = asyncio.create_task(proxy.serve(stop))
        await asyncio.sleep(0.1)
        reader, writer = await asyncio.open_connection("127.0.0.1", port)
        start = time.monotonic()
        for i in range(50):
            writer.write(bytes([i]))
            await writer.drain()
        got = b""
        while len(got) < 50:
            got += await reader.read(1024)
        elapsed = time.monotonic() - start
        writer.close()
        stop.set()
        await task
        server.close()
        return elapsed, got

    elapsed, got = asyncio.run(main())
    assert got == bytes(range(50))  # jitter never reorders a byte stream
    assert elapsed >= 0.040  # two directions at ≥ 20 ms each


def test_nft_rules_drop_a_share_of_packets_to_the_peer():
    rules = nft_loss_rules("myo", "198.18.0.1", 5)
    assert rules[-1][-6:] == ["mod", "100", "<", "5", "counter", "drop"] and "198.18.0.1" in rules[-1]
