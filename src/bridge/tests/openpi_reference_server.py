#!/usr/bin/python3
"""A policy server built from the Python parts openpi's serve_policy.py uses
(the `websockets` asyncio server, `msgpack`, numpy arrays in openpi-client's
msgpack-numpy convention), to check the C++ bridge against real Python
encoders rather than against itself.

Protocol as openpi's websocket policy server: metadata first; per request
one observation map in, one map with "actions" and timings out; on an
exception the traceback as a text frame and close 1011; GET /healthz -> 200.

Policy rule (same as openpi_test_server.h): actions[k, j] = state[j] +
0.01 (k + 1) for the 6 joints, actions[k, 6] = 0.8 for k < H/2 else 0.2.
A prompt of "raise" raises inside the policy; a prompt "dtype=<f2" answers
with that action dtype (default --dtype).

Usage: openpi_reference_server.py --dtype <f4 ; prints "PORT <n>" when ready.
"""
import argparse
import asyncio
import http
import sys
import traceback

import msgpack
import numpy as np
import websockets
import websockets.server


def pack_default(obj):
    # openpi-client's convention: numpy arrays and scalars as maps with bytes keys.
    if isinstance(obj, np.ndarray):
        if obj.dtype.kind in ("V", "O", "c"):
            raise ValueError(f"unsupported dtype {obj.dtype}")
        return {b"__ndarray__": True, b"data": obj.tobytes(), b"dtype": obj.dtype.str, b"shape": obj.shape}
    if isinstance(obj, np.generic):
        return {b"__npgeneric__": True, b"data": obj.item(), b"dtype": obj.dtype.str}
    return obj


def object_hook(d):
    if b"__ndarray__" in d:
        return np.ndarray(buffer=d[b"data"], dtype=np.dtype(d[b"dtype"]), shape=d[b"shape"])
    if b"__npgeneric__" in d:
        return np.dtype(d[b"dtype"]).type(d[b"data"])
    return d


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--dtype", default="<f4")
    ap.add_argument("--horizon", type=int, default=50)
    ap.add_argument("--dim", type=int, default=32)
    args = ap.parse_args()
    packer = msgpack.Packer(default=pack_default)

    def infer(obs):
        if obs["prompt"] == "raise":
            raise RuntimeError("policy raised on purpose")
        state = obs["observation/state"]
        for key in ("observation/image", "observation/wrist_image"):
            img = obs[key]
            assert img.dtype == np.uint8 and img.shape == (224, 224, 3), (key, img.dtype, img.shape)
        assert state.dtype == np.float32 and state.shape == (7,), (state.dtype, state.shape)
        h = args.horizon
        dtype = obs["prompt"][6:] if obs["prompt"].startswith("dtype=") else args.dtype
        actions = np.zeros((h, args.dim), dtype=np.float64)
        actions[:, :6] = state[None, :6].astype(np.float64) + 0.01 * (np.arange(h)[:, None] + 1)
        actions[:, 6] = np.where(np.arange(h) < h // 2, 0.8, 0.2)
        return {
            "actions": actions.astype(np.dtype(dtype)),
            "policy_timing": {"infer_ms": np.float64(2.5)},
            "mean_image": np.float32(obs["observation/image"].mean()),
        }

    async def handler(ws, path=None):
        await ws.send(packer.pack({"server": "python-reference", "action_horizon": args.horizon,
                                   "state_dim": np.int64(7)}))
        while True:
            try:
                obs = msgpack.unpackb(await ws.recv(), object_hook=object_hook)
                reply = infer(obs)
                reply["server_timing"] = {"infer_ms": 1.0}
                await ws.send(packer.pack(reply))
            except websockets.ConnectionClosed:
                break
            except Exception:
                await ws.send(traceback.format_exc())
                await ws.close(code=1011, reason="Internal server error. Traceback included in previous frame.")
                break

    async def health(path, request_headers):
        if path == "/healthz":
            return http.HTTPStatus.OK, [], b"OK\n"
        return None

    async def run():
        async with websockets.server.serve(handler, "127.0.0.1", 0, compression=None, max_size=None,
                                           process_request=health) as server:
            port = server.sockets[0].getsockname()[1]
            print(f"PORT {port}", flush=True)
            # Stop when the test closes our stdin.
            loop = asyncio.get_running_loop()
            await loop.run_in_executor(None, sys.stdin.read)

    asyncio.run(run())


if __name__ == "__main__":
    main()
