"""Peer figure for `raster_fwd_bwd_256`: Mitsuba 3 (variant llvm_ad_rgb, Dr.Jit's LLVM CPU backend)
rendering and differentiating the same mesh as render/bench_raster.cpp: the lumpy torus of
render/test_meshes.cpp (100 x 50 grid, 10,000 faces), 10 views at 256x256 on a ring at distance 6
(vertical FOV 25 degrees), diffuse BSDF under a constant and a directional light, 1 sample per
pixel, loss = mean((image - 0.5)^2) per view, gradient to the vertex positions.

The integrator is `prb` (interior gradients only, the cheapest differentiable path). Others can be
listed with --integrators, e.g. `direct_projective`, which adds visibility/silhouette gradients
(the counterpart of our soft silhouette) but did not finish one warm-up and three steps in 300 s
on our 2-core machine, so it is not timed by default. Prints one JSON object per line like
torch_bench.py: {"name", "value", "unit", "peer", "median_ms", "min_ms", "reps"}; value is ms per
view. The first integrator's line is named raster_fwd_bwd_256 (the figure `pony bench` sets
beside ours); further integrators' lines are named raster_fwd_bwd_256_<integrator>.

It takes the options `pony bench --peer-script` passes to every peer script: --only (it prints
nothing unless raster_fwd_bwd_256 is listed), --threads, --min-time, --min-reps and --repeat
(0: time-based, at least --min-time seconds and --min-reps steps).

Needs Mitsuba 3 from PyPI (pip install mitsuba drjit) and Debian's libllvm19; DRJIT_LIBLLVM_PATH
is set to it when not already set.
Usage: python mitsuba_raster.py [--threads 2] [--views 10] [--size 256] [--repeat 0]
                                [--min-time 0.5] [--min-reps 5] [--integrators prb]
  or:  pony bench raster_fwd_bwd_256 --peer-python VENV/bin/python --peer-script bench/peers/mitsuba_raster.py
"""
import argparse
import glob
import json
import math
import os
import statistics
import struct
import sys
import tempfile
import time


def torus(nu, nv, major=1.0, minor=0.4, bumps=0.25):
    verts = []
    for i in range(nu):
        for j in range(nv):
            u, v = 2 * math.pi * i / nu, 2 * math.pi * j / nv
            r = minor * (1 + bumps * math.sin(5 * u) * math.cos(3 * v))
            verts.append(((major + r * math.cos(v)) * math.cos(u), r * math.sin(v), (major + r * math.cos(v)) * math.sin(u)))
    faces = []
    idx = lambda i, j: ((i + nu) % nu) * nv + (j + nv) % nv
    for i in range(nu):
        for j in range(nv):
            a, b, c, d = idx(i, j), idx(i + 1, j), idx(i + 1, j + 1), idx(i, j + 1)
            faces += [(a, c, b), (a, d, c)]
    return verts, faces


def write_ply(path, verts, faces):
    with open(path, "wb") as f:
        f.write(("ply\nformat binary_little_endian 1.0\nelement vertex %d\nproperty float x\nproperty float y\n"
                 "property float z\nelement face %d\nproperty list uchar int vertex_indices\nend_header\n"
                 % (len(verts), len(faces))).encode())
        for v in verts:
            f.write(struct.pack("<3f", *v))
        for t in faces:
            f.write(struct.pack("<B3i", 3, *t))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--views", type=int, default=10)
    ap.add_argument("--size", type=int, default=256)
    ap.add_argument("--repeat", type=int, default=0)
    ap.add_argument("--min-time", type=float, default=0.5)
    ap.add_argument("--min-reps", type=int, default=5)
    ap.add_argument("--only", default="raster_fwd_bwd_256")
    ap.add_argument("--integrators", default="prb")
    args = ap.parse_args()
    if "raster_fwd_bwd_256" not in args.only.split(","):
        return 0
    if "DRJIT_LIBLLVM_PATH" not in os.environ:
        cands = sorted(glob.glob("/usr/lib/llvm-19/lib/libLLVM*.so*") + glob.glob("/usr/lib/x86_64-linux-gnu/libLLVM-19.so*"))
        if cands:
            os.environ["DRJIT_LIBLLVM_PATH"] = cands[0]
    try:
        import drjit as dr
        import mitsuba as mi
        mi.set_variant("llvm_ad_rgb")
    except Exception as e:  # no Mitsuba or no LLVM: say so, as one JSON line, and succeed
        print(json.dumps({"name": "raster_fwd_bwd_256", "peer": "mitsuba3", "error": str(e)}))
        return 0
    dr.set_thread_count(args.threads)

    verts, faces = torus(100, 50)
    tmp = tempfile.mkdtemp(prefix="pony-mitsuba-")
    ply = os.path.join(tmp, "torus.ply")
    write_ply(ply, verts, faces)
    sensors = {}
    for v in range(args.views):
        a = 2 * math.pi * v / args.views + 0.3
        origin = [6 * (-math.sin(a)), 6 * 0.2, 6 * math.cos(a)]
        sensors["sensor%d" % v] = {
            "type": "perspective", "fov": 25, "fov_axis": "y", "near_clip": 0.1, "far_clip": 1000,
            "to_world": mi.ScalarTransform4f().look_at(origin=origin, target=[0, 0, 0], up=[0, 1, 0]),
            "film": {"type": "hdrfilm", "width": args.size, "height": args.size, "rfilter": {"type": "box"},
                     "pixel_format": "rgb"},
            "sampler": {"type": "independent", "sample_count": 1},
        }
    for k, integrator in enumerate(args.integrators.split(",")):
        name = "raster_fwd_bwd_256" if k == 0 else "raster_fwd_bwd_256_" + integrator
        try:
            scene = mi.load_dict({
                "type": "scene",
                "integrator": {"type": integrator, "max_depth": 2} if integrator == "prb" else {"type": integrator},
                "mesh": {"type": "ply", "filename": ply, "bsdf": {"type": "diffuse"}},
                "sky": {"type": "constant", "radiance": {"type": "rgb", "value": 0.3}},
                "sun": {"type": "directional", "direction": [-0.3, -0.8, -0.5], "irradiance": {"type": "rgb", "value": 2.0}},
                **sensors,
            })
        except Exception as e:
            print(json.dumps({"name": name, "peer": "mitsuba " + integrator, "error": str(e)}))
            continue
        params = mi.traverse(scene)
        key = "mesh.vertex_positions"
        dr.enable_grad(params[key])
        params.update()

        def step():
            for v in range(args.views):
                img = mi.render(scene, params, sensor=v, spp=1, seed=v)
                loss = dr.mean(dr.square(img - 0.5), axis=None)
                dr.backward(loss)
            g = dr.grad(params[key])
            dr.eval(g)
            dr.sync_thread()

        step()  # warm-up: JIT compilation (cached by Dr.Jit afterwards)
        times = []
        start = time.perf_counter()
        while (len(times) < args.repeat if args.repeat > 0 else
               len(times) < args.min_reps or time.perf_counter() - start < args.min_time):
            t0 = time.perf_counter()
            step()
            times.append(1000 * (time.perf_counter() - t0))
        med = statistics.median(times)
        rec = {"name": name, "value": med / args.views, "unit": "ms/view",
               "peer": "mitsuba %s %s %d threads" % (mi.__version__, integrator, args.threads), "median_ms": med, "min_ms": min(times), "reps": len(times),
               "views": args.views, "size": args.size, "faces": len(faces), "threads": args.threads}
        print(json.dumps(rec))
        sys.stdout.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
