#!/usr/bin/env python3
"""A Foxglove WebSocket client that subscribes to every channel a server advertises and drains
them, as the Foxglove app does, counting messages per topic (for scripts/watchers-cost.sh);
prints the counts after SECONDS or at SIGTERM.

    python3 scripts/foxglove-client.py ws://127.0.0.1:8765 SECONDS

Needs the `websockets` package from PyPI (`pip install websockets`)."""
import asyncio, collections, json, os, signal, sys

import websockets


counts = collections.Counter()


def report(*_):
    print(" ".join(f"{t} {n}" for t, n in sorted(counts.items())), flush=True)
    # Not sys.exit: raised from a signal handler inside the event loop, its SystemExit went to
    # asyncio's shutdown, which could wait on the connection's close for good (a run of
    # scripts/watchers-cost.sh hung on it for 14 minutes after its server had gone).
    os._exit(0)


async def main(url, secs):
    topics, subs = {}, {}
    async with websockets.connect(url, subprotocols=["foxglove.sdk.v1"], max_size=None) as ws:
        async def read():
            async for msg in ws:
                if isinstance(msg, str):
                    m = json.loads(msg)
                    if m.get("op") == "advertise":
                        new = []
                        for c in m["channels"]:
                            topics[c["id"]] = c["topic"]
                            sid = len(subs) + 1
                            subs[sid] = c["id"]
                            new.append({"id": sid, "channelId": c["id"]})
                        await ws.send(json.dumps({"op": "subscribe", "subscriptions": new}))
                elif msg[0] == 1:
                    sid = int.from_bytes(msg[1:5], "little")
                    counts[topics.get(subs.get(sid), "?")] += 1
        try:
            await asyncio.wait_for(read(), secs)
        except asyncio.TimeoutError:
            pass
    report()


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    signal.signal(signal.SIGTERM, report)
    asyncio.run(main(sys.argv[1], float(sys.argv[2])))
