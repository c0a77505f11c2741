"""Service load check: a real `nearlimits serve` on 127.0.0.1, concurrent envelope requests and robustness.

    .venv/bin/python bench/load_test.py [--requests 20] [--samples 10000] [--timeout-s 600]

1. starts the server (API only, debug routes on) on a free loopback port;
2. one cold request (includes the XLA compile), then N concurrent envelope requests with distinct
   seeds (all computed) from --clients clients (distinct X-Forwarded-For, the trusted-proxy
   setting on), then the same N again (all from the cache): p50 / p95 / max latency, 0 errors;
   then a further client queues more jobs than its per-client bound: the extra ones are refused
   with 429 naming the limit (max_jobs_per_client);
3. a client that disconnects mid-computation: time until the pool is idle again;
4. a job that raises: marked failed, the server keeps answering;
5. stops the server with Ctrl-C (SIGINT) and checks it exits cleanly.
Only loopback addresses; the whole run is bounded by --timeout-s and stops by itself.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import platform
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def pct(values, q):
    v = sorted(values)
    return v[min(len(v) - 1, max(0, int(round(q / 100 * (len(v) - 1)))))]


def client_address(i: int) -> str:
    """The i-th simulated client (a documentation address, RFC 5737)."""
    return f"192.0.2.{10 + i}"


async def concurrent(url, bodies, timeout_s, clients=1):
    async with httpx.AsyncClient(base_url=url, timeout=timeout_s) as client:

        async def one(k_body):
            k, body = k_body
            t0 = time.perf_counter()
            headers = {"x-forwarded-for": client_address(k % clients)}
            r = await client.post("/api/envelope", json=body, headers=headers)
            ok = r.status_code == 200 and len(r.json()["accelerations"]) == body["samples"]
            return time.perf_counter() - t0, ok, r.status_code, r.json()["summary"]["cached"] if ok else None

        return await asyncio.gather(*(one(kb) for kb in enumerate(bodies)))


def over_the_job_bound(url, client, extra=2):
    """Queue debug jobs for one more client until its bound refuses them, plus ``extra`` more."""
    headers = {"x-forwarded-for": client}
    codes, refusal, ids = [], None, []
    for _ in range(64):
        r = httpx.post(url + "/api/jobs/debug/sleep?seconds=30", headers=headers)
        codes.append(r.status_code)
        if r.status_code == 202:
            ids.append(r.json()["url"])
        else:
            refusal = refusal or r.json()["detail"][0]
            extra -= 1
            if extra < 0:
                break
    for job_url in ids:
        httpx.delete(url + job_url)
    return {"accepted": codes.count(202), "refused": codes.count(429), "first_refusal": refusal}


def wait_idle(url, timeout_s):
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < timeout_s:
        h = httpx.get(url + "/api/health", timeout=5).json()
        if h["active_requests"] == 0 and h["jobs_running"] == 0:
            return time.perf_counter() - t0, h
        time.sleep(0.05)
    raise RuntimeError("the pool never went idle")


# main() is one scripted scenario read top to bottom (start the server, load it, disconnect, fail a
# job, stop it), each step recording its figures in `out`; splitting it would only pass `out` around.
def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--requests", type=int, default=20)
    ap.add_argument("--clients", type=int, default=4, help="distinct clients sharing the concurrent requests")
    ap.add_argument("--samples", type=int, default=10_000)
    ap.add_argument("--vx", type=float, default=20.0)
    ap.add_argument("--timeout-s", type=float, default=600.0)
    ap.add_argument("--json", type=Path, default=None, help="also write the figures here")
    args = ap.parse_args()

    port = free_port()
    url = f"http://127.0.0.1:{port}"
    data_dir = tempfile.mkdtemp(prefix="nearlimits-load-")
    env = {
        **os.environ,
        "NEARLIMITS_DATA_DIR": data_dir,
        "NEARLIMITS_ENABLE_DEBUG_ROUTES": "true",
        "NEARLIMITS_TRUST_FORWARDED_FOR": "true",
        "NEARLIMITS_CACHE_SIZE": str(2 * args.requests + 8),
        "PYTHONUNBUFFERED": "1",
    }
    exe = Path(sys.executable).with_name("nearlimits")
    server = subprocess.Popen(
        [str(exe), "serve", "--host", "127.0.0.1", "--port", str(port), "--no-viewer", "--log-level", "warning"],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    deadline = time.monotonic() + args.timeout_s
    signal.signal(signal.SIGALRM, lambda *_: (server.kill(), sys.exit("load test: timed out")))
    signal.alarm(int(args.timeout_s))
    out: dict = {
        "date": time.strftime("%Y-%m-%d"),
        "machine": f"{platform.machine()}, {os.cpu_count()} CPUs, {platform.python_version()}",
        "requests": args.requests,
        "clients": args.clients,
        "samples": args.samples,
        "vx": args.vx,
    }
    try:
        while time.monotonic() < deadline:
            try:
                if httpx.get(url + "/api/health", timeout=1).status_code == 200:
                    break
            except httpx.HTTPError:
                time.sleep(0.2)
        health = httpx.get(url + "/api/health").json()
        out["worker_count"] = health["limits"]["worker_count"]

        body = {"vx": args.vx, "samples": args.samples, "seed": 10_000}
        t0 = time.perf_counter()
        r = httpx.post(url + "/api/envelope", json=body, timeout=args.timeout_s)
        r.raise_for_status()
        out["cold_s"] = time.perf_counter() - t0
        out["compute_s_one"] = r.json()["summary"]["elapsed_s"]

        bodies = [{"vx": args.vx, "samples": args.samples, "seed": i} for i in range(args.requests)]
        t0 = time.perf_counter()
        res = asyncio.run(concurrent(url, bodies, args.timeout_s, args.clients))
        wall = time.perf_counter() - t0
        lat = [x[0] for x in res]
        out["computed"] = {
            "ok": sum(x[1] for x in res),
            "errors": sum(not x[1] for x in res),
            "wall_s": wall,
            "p50_s": statistics.median(lat),
            "p95_s": pct(lat, 95),
            "max_s": max(lat),
            "cached": sum(bool(x[3]) for x in res),
        }
        t0 = time.perf_counter()
        res = asyncio.run(concurrent(url, bodies, args.timeout_s, args.clients))
        lat = [x[0] for x in res]
        out["cached"] = {
            "ok": sum(x[1] for x in res),
            "errors": sum(not x[1] for x in res),
            "wall_s": time.perf_counter() - t0,
            "p50_s": statistics.median(lat),
            "p95_s": pct(lat, 95),
            "max_s": max(lat),
            "cached": sum(bool(x[3]) for x in res),
        }

        out["job_bound"] = over_the_job_bound(url, client_address(args.clients))
        out["job_bound"]["limit"] = health["limits"]["max_jobs_per_client"]
        wait_idle(url, 60)

        # A client that gives up mid-computation: the work must stop, not run to the end.
        big = {"vx": args.vx, "samples": 200_000, "seed": 777, "include_points": False}
        t0 = time.perf_counter()
        try:
            httpx.post(url + "/api/envelope", json=big, timeout=httpx.Timeout(10.0, read=1.0))
            out["disconnect"] = {"note": "finished within 1 s: nothing to cancel"}
        except httpx.ReadTimeout:
            idle_s, h = wait_idle(url, 120)
            full = httpx.post(url + "/api/envelope", json=big, timeout=args.timeout_s).json()["summary"]
            out["disconnect"] = {
                "idle_after_s": idle_s + 1.0,
                "active_after": h["active_requests"],
                "full_request_compute_s": full["elapsed_s"],
                "was_cached": full["cached"],
            }

        # A job that raises.
        job = httpx.post(url + "/api/jobs/debug/fail").json()
        time.sleep(0.3)
        status = httpx.get(url + job["url"]).json()
        after = httpx.post(url + "/api/envelope", json={**body, "seed": 4242}, timeout=args.timeout_s)
        listed = {j["id"]: j["status"] for j in httpx.get(url + "/api/jobs").json()}
        out["failing_job"] = {
            "status": status["status"],
            "error": status["error"],
            "listed_by_api_jobs": listed.get(job["id"]),
            "server_still_serves": after.status_code == 200,
        }
    finally:
        server.send_signal(signal.SIGINT)
        try:
            log, _ = server.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            server.kill()
            log, _ = server.communicate()
        out["clean_exit"] = server.returncode == 0 and "stopped" in log
        signal.alarm(0)
    print(json.dumps(out, indent=1))
    c, k = out["computed"], out["cached"]
    print(
        f"\n| {out['date']} | {out['machine']} | {args.requests} x {args.samples} samples | "
        f"computed: p50 {c['p50_s']:.2f} s, p95 {c['p95_s']:.2f} s, {c['errors']} errors | "
        f"cached: p50 {k['p50_s'] * 1000:.0f} ms, p95 {k['p95_s'] * 1000:.0f} ms |"
    )
    if args.json:
        args.json.write_text(json.dumps(out, indent=1))
    refusal = out["job_bound"]["first_refusal"] or {}
    bad = (
        c["errors"]
        or refusal.get("field") != "max_jobs_per_client"
        or out["job_bound"]["accepted"] != out["job_bound"]["limit"]
        or k["errors"]
        or out["failing_job"]["status"] != "failed"
        or not out["failing_job"]["server_still_serves"]
    )
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
