"""Peer figures for `pony bench`, measured in the same session (PyTorch CPU, and Eigen with OpenMP).

Prints one JSON object per line: {"name", "value", "unit", "peer", "median_ms", "min_ms", "reps"}.
`pony bench --peer-python PYTHON` runs this script and puts its figures beside its own; it can
also be run by hand. The workloads mirror the C++ benchmarks (bench/*.cpp):

  mlp_fwd_bwd     Linear(3,256)-ReLU-Linear(256,256)-ReLU-Linear(256,4) on 4096 points,
                  loss = mean(out**2), forward + backward, ms (as ../../../shared/peers/torch_peer.py).
  tape_overhead   a chain of 10^4 alternating mul/add ops on a 16-element tensor that requires
                  grad, then backward, ns per op. Measured through TorchScript (the ops are
                  dispatched from C++, as our tape's are) and, as tape_overhead_eager, from Python.
  gemm_512        512^3 SGEMM, GFLOP/s: Eigen 3 with OpenMP (eigen_gemm.cpp, compiled here with the
                  system compiler and cached), and torch.mm as gemm_512_torch.
  vit_s8_256      DINO ViT-S/8 forward on one 256x256 image (1025 tokens), random weights, batch 1,
                  ms: timm's vit_small_patch8_224 built at img_size 256 (its 28x28 pos-embed
                  resampled to 32x32 once at build time, as pony resamples per forward), under
                  inference_mode; a hand-written equivalent when timm is not installed.

Timing: warm-up, then the median of repeated runs (at least --min-time seconds and --min-reps
runs, or exactly --repeat runs).
Usage: python torch_bench.py [--threads 2] [--only mlp_fwd_bwd,tape_overhead,gemm_512]
                             [--min-time 0.5] [--repeat N] [--no-eigen]
"""
import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
import warnings

HERE = os.path.dirname(os.path.abspath(__file__))
ALL = ["gemm_512", "tape_overhead", "mlp_fwd_bwd", "transformer_fwd_bwd", "dmtet_64", "dmtet_128", "vit_s8_256"]
# Grid vertex counts of pony's tet grids (render/tetgrid.h): (res/2 + 1)^3.
DMTET_POINTS = {"dmtet_64": 33 ** 3, "dmtet_128": 65 ** 3}


def emit(**kw):
    print(json.dumps(kw), flush=True)


def measure(fn, min_time, min_reps, repeat, warmup_time=0.1, warmup_min=3):
    t0 = time.perf_counter()
    n = 0
    while n < warmup_min or time.perf_counter() - t0 < warmup_time:
        fn()
        n += 1
    ts = []
    total = 0.0
    while True:
        t = time.perf_counter()
        fn()
        dt = time.perf_counter() - t
        ts.append(dt)
        total += dt
        if repeat > 0:
            if len(ts) >= repeat:
                break
        elif (total >= min_time and len(ts) >= min_reps) or total > 20 * max(min_time, 0.05):
            break
    return statistics.median(ts), min(ts), len(ts)


def bench_mlp(torch, a, peer):
    import torch.nn as nn
    torch.manual_seed(0)
    mlp = nn.Sequential(nn.Linear(3, 256), nn.ReLU(), nn.Linear(256, 256), nn.ReLU(), nn.Linear(256, 4))
    p = torch.randn(4096, 3)

    def step():
        mlp.zero_grad(set_to_none=True)
        mlp(p).pow(2).mean().backward()

    med, best, reps = measure(step, a.min_time, a.min_reps, a.repeat)
    emit(name="mlp_fwd_bwd", value=med * 1e3, unit="ms", peer=peer, median_ms=med * 1e3, min_ms=best * 1e3, reps=reps)


def bench_transformer(torch, a, peer):
    # The workload of ../shared/peers/torch_peer.py: 4-layer post-LN encoder, d 256, 4 heads, ff 1024.
    import torch.nn as nn
    torch.manual_seed(0)
    layer = nn.TransformerEncoderLayer(d_model=256, nhead=4, dim_feedforward=1024, dropout=0.0, batch_first=True)
    enc = nn.TransformerEncoder(layer, num_layers=4, enable_nested_tensor=False)
    x = torch.randn(8, 10, 256)

    def step():
        enc.zero_grad(set_to_none=True)
        enc(x).pow(2).mean().backward()

    med, best, reps = measure(step, a.min_time, a.min_reps, a.repeat)
    emit(name="transformer_fwd_bwd", value=med * 1e3, unit="ms", peer=peer, median_ms=med * 1e3, min_ms=best * 1e3,
         reps=reps)


def bench_sdf_mlp(torch, a, peer, name):
    # The reference SDF field on every grid vertex: mirrored input, 8-frequency harmonic embedding
    # (w_k = 0.9*2*pi/7 * 2^k), Linear(51,256)+ReLU, 4 x [Linear(256,256,no bias)+ReLU],
    # Linear(256,1,no bias), plus the ellipsoid prior; loss = mean(sdf^2); forward + backward.
    import math
    import torch.nn as nn
    torch.manual_seed(0)
    n = DMTET_POINTS[name]
    p = (torch.rand(n, 3) - 0.5) * 7
    freqs = 0.9 * 2 * math.pi / 7 * (2.0 ** torch.arange(8))
    layers = [nn.Linear(51, 256), nn.ReLU()]
    for _ in range(4):
        layers += [nn.Linear(256, 256, bias=False), nn.ReLU()]
    layers += [nn.Linear(256, 1, bias=False)]
    mlp = nn.Sequential(*layers)

    def step():
        mlp.zero_grad(set_to_none=True)
        q = torch.cat([p[:, :1].abs(), p[:, 1:]], 1)
        xf = (q[:, :, None] * freqs).reshape(n, 24)
        emb = torch.cat([q, xf.sin(), xf.cos()], 1)
        prior = 1.05 - (q * torch.tensor([1.0, 1.0, 0.5])).norm(dim=1, keepdim=True)
        (mlp(emb) + prior).pow(2).mean().backward()

    med, best, reps = measure(step, a.min_time, 3, a.repeat)
    emit(name=name, value=med * 1e3, unit="ms", peer=peer + " (SDF MLP only)", median_ms=med * 1e3,
         min_ms=best * 1e3, reps=reps)


def vit_s8_model(torch):
    # timm's ViT-S/8 at 256 (dynamic pos-embed resampling would add ~0.1 ms); else the same
    # computation written out (pre-LN blocks, qkv bias, SDPA attention, erf GELU, eps 1e-6).
    try:
        import timm
        m = timm.create_model("vit_small_patch8_224", pretrained=False, img_size=256, num_classes=0)
        return m.eval(), "timm " + timm.__version__
    except Exception:
        pass
    import torch.nn as nn
    import torch.nn.functional as F

    class Block(nn.Module):
        def __init__(self, d=384, h=6):
            super().__init__()
            self.h = h
            self.norm1, self.norm2 = nn.LayerNorm(d, eps=1e-6), nn.LayerNorm(d, eps=1e-6)
            self.qkv, self.proj = nn.Linear(d, 3 * d), nn.Linear(d, d)
            self.fc1, self.fc2 = nn.Linear(d, 4 * d), nn.Linear(4 * d, d)

        def forward(self, x):
            B, N, C = x.shape
            q, k, v = self.qkv(self.norm1(x)).reshape(B, N, 3, self.h, C // self.h).permute(2, 0, 3, 1, 4)
            x = x + self.proj(F.scaled_dot_product_attention(q, k, v).transpose(1, 2).reshape(B, N, C))
            return x + self.fc2(F.gelu(self.fc1(self.norm2(x))))

    class ViT(nn.Module):
        def __init__(self):
            super().__init__()
            self.patch = nn.Conv2d(3, 384, 8, 8)
            self.cls = nn.Parameter(torch.randn(1, 1, 384) * 0.02)
            self.pos = nn.Parameter(torch.randn(1, 1025, 384) * 0.02)
            self.blocks = nn.Sequential(*[Block() for _ in range(12)])
            self.norm = nn.LayerNorm(384, eps=1e-6)

        def forward(self, x):
            t = self.patch(x).flatten(2).transpose(1, 2)
            t = torch.cat((self.cls.expand(x.shape[0], -1, -1), t), 1) + self.pos
            return self.norm(self.blocks(t))

    return ViT().eval(), "hand-written (timm unavailable)"


def bench_vit(torch, a, peer):
    torch.manual_seed(0)
    model, what = vit_s8_model(torch)
    x = torch.rand(1, 3, 256, 256)

    def step():
        with torch.inference_mode():
            model.forward_features(x) if hasattr(model, "forward_features") else model(x)

    med, best, reps = measure(step, a.min_time, min(a.min_reps, 5), a.repeat, warmup_time=0, warmup_min=1)
    emit(name="vit_s8_256", value=med * 1e3, unit="ms", peer=peer + " " + what + " vit_small_patch8 at 256",
         median_ms=med * 1e3, min_ms=best * 1e3, reps=reps)


def bench_tape(torch, a, peer):
    n_ops = 10000
    x = torch.randn(16, requires_grad=True)
    c = torch.rand(16) * 0.002 + 0.999  # near 1 so that values and gradients stay normal numbers
    d = torch.rand(16) * 0.002 - 0.001
    ones = torch.ones(16)

    def eager():
        y = x
        for _ in range(n_ops // 2):
            y = y * c
            y = y + d
        y.backward(ones)

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")

            @torch.jit.script
            def chain(x: torch.Tensor, c: torch.Tensor, d: torch.Tensor, n: int) -> torch.Tensor:
                y = x
                for _ in range(n):
                    y = y * c
                    y = y + d
                return y

        def scripted():
            chain(x, c, d, n_ops // 2).backward(ones)

        med, best, reps = measure(scripted, a.min_time, a.min_reps, a.repeat, warmup_min=5)
        emit(name="tape_overhead", value=med / n_ops * 1e9, unit="ns/op", peer=peer + " TorchScript",
             median_ms=med * 1e3, min_ms=best * 1e3, reps=reps)
    except Exception as e:  # TorchScript is deprecated; fall back to the eager figure
        emit(name="tape_overhead_script_error", error=str(e))
    med, best, reps = measure(eager, a.min_time, min(a.min_reps, 5), a.repeat)
    emit(name="tape_overhead_eager", value=med / n_ops * 1e9, unit="ns/op", peer=peer + " eager (Python loop)",
         median_ms=med * 1e3, min_ms=best * 1e3, reps=reps)


def bench_gemm_torch(torch, a, peer):
    n = 512
    A = torch.randn(n, n)
    B = torch.randn(n, n)
    C = torch.empty(n, n)
    med, best, reps = measure(lambda: torch.mm(A, B, out=C), a.min_time, a.min_reps, a.repeat)
    emit(name="gemm_512_torch", value=2 * n ** 3 / med / 1e9, unit="GFLOP/s", peer=peer + " torch.mm",
         median_ms=med * 1e3, min_ms=best * 1e3, reps=reps)


def bench_gemm_eigen(a):
    src = os.path.join(HERE, "eigen_gemm.cpp")
    cxx = os.environ.get("CXX") or shutil.which("c++") or shutil.which("g++")
    if not cxx or not os.path.exists(src):
        emit(name="gemm_512_error", error="no C++ compiler or eigen_gemm.cpp missing")
        return
    cache = os.path.join(os.environ.get("XDG_CACHE_HOME", os.path.join(tempfile.gettempdir())), "pony-bench-peers")
    os.makedirs(cache, exist_ok=True)
    exe = os.path.join(cache, "eigen_gemm")
    if not os.path.exists(exe) or os.path.getmtime(exe) < os.path.getmtime(src):
        cmd = [cxx, "-O3", "-march=native", "-fopenmp", "-DNDEBUG", "-I/usr/include/eigen3", src, "-o", exe + ".tmp"]
        r = subprocess.run(cmd, capture_output=True, text=True)
        if r.returncode != 0:
            emit(name="gemm_512_error", error="compiling eigen_gemm.cpp failed: " + r.stderr[-400:])
            return
        os.replace(exe + ".tmp", exe)
    env = dict(os.environ, OMP_NUM_THREADS=str(a.threads))
    args = [exe, str(a.threads), str(a.min_time), str(a.min_reps), str(a.repeat)]
    r = subprocess.run(args, capture_output=True, text=True, env=env)
    if r.returncode != 0:
        emit(name="gemm_512_error", error="eigen_gemm failed: " + r.stderr[-400:])
        return
    sys.stdout.write(r.stdout)
    sys.stdout.flush()


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--only", default=",".join(ALL))
    ap.add_argument("--min-time", type=float, default=0.5)
    ap.add_argument("--min-reps", type=int, default=10)
    ap.add_argument("--repeat", type=int, default=0)
    ap.add_argument("--no-eigen", action="store_true")
    a = ap.parse_args()
    # Benchmarks this script has no peer for (e.g. raster_fwd_bwd_256) are skipped.
    only = [s for s in a.only.split(",") if s in ALL]
    if "gemm_512" in only and not a.no_eigen:
        bench_gemm_eigen(a)
    try:
        import torch
    except Exception as e:
        emit(name="error", error=f"import torch failed: {e}")
        return 1
    torch.set_num_threads(a.threads)
    peer = f"pytorch {torch.__version__.split('+')[0]} {torch.get_num_threads()} threads"
    if "gemm_512" in only:
        bench_gemm_torch(torch, a, peer)
    if "tape_overhead" in only:
        bench_tape(torch, a, peer)
    if "mlp_fwd_bwd" in only:
        bench_mlp(torch, a, peer)
    if "transformer_fwd_bwd" in only:
        bench_transformer(torch, a, peer)
    for name in ("dmtet_64", "dmtet_128"):
        if name in only:
            bench_sdf_mlp(torch, a, peer, name)
    if "vit_s8_256" in only:
        bench_vit(torch, a, peer)
    return 0


if __name__ == "__main__":
    sys.exit(main())
