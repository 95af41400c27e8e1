#!/usr/bin/env python3
"""Independent NumPy implementation of the standard benchmark workload (shared/bench/SPEC.md).

It regenerates, byte for byte, what ``boxwood-spec`` (Rust) writes, so the two can be compared:

    python3 scripts/spec_reference.py blobs OUT.mesh
    python3 scripts/spec_reference.py rays MESH.mesh primary|incoherent OUT.rays

``blobs`` writes the procedural mesh of SPEC section 3.2 as a ``.mesh`` file; ``rays`` writes one ray set of
SPEC section 4 for the mesh in a ``.mesh`` file. Everything is computed with float64 NumPy arrays, one
ufunc per spec operation in the order the spec writes it (NumPy never fuses multiply-adds), and 64-bit
unsigned integers that wrap around. Requires numpy.
"""

import argparse
import sys

import numpy as np

GAMMA = np.uint64(0x9E3779B97F4A7C15)
BLOBS_SEED = 0x5EED0B10B5
INCOHERENT_SEED = 0x1BADB002C0FFEE
RAY_COUNT = 1 << 20
IMAGE_SIZE = 1024
EYE_OFFSET = (0.55, 0.40, 1.10)
HALF_HEIGHT = 0.4
BLOB_COUNT = 96
FACE_GRID = 32


# --- splitmix64 (SPEC section 2), vectorised over arrays of generator states -------------------------------

def mix64(z):
    """The splitmix64 output function, elementwise on a uint64 array."""
    with np.errstate(over="ignore"):
        z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


def nth_outputs(seed, count):
    """Outputs 0..count-1 of a generator seeded with ``seed``: mix64(seed + (k + 1) * GAMMA)."""
    k = np.arange(1, count + 1, dtype=np.uint64)
    with np.errstate(over="ignore"):
        return mix64(np.uint64(seed) + k * GAMMA)


def u01(bits):
    """Uniform doubles in [0, 1) from uint64 outputs: the top 53 bits times 2^-53 (exact)."""
    return (bits >> np.uint64(11)).astype(np.float64) * (2.0 ** -53)


def next_u01(states, mask=None):
    """Advances the generators ``states`` (in place; only where ``mask``) and returns their u01 draws."""
    with np.errstate(over="ignore"):
        if mask is None:
            states += GAMMA
            return u01(mix64(states))
        states[mask] += GAMMA
        return u01(mix64(states[mask]))


# --- files (SPEC section 1) ------------------------------------------------------------------------------

def mesh_file_bytes(positions, indices):
    """The bytes of a .mesh file from float32 positions (nv, 3) and uint32 indices (nt, 3)."""
    header = b"ABMESH01" + np.array([len(positions), len(indices)], "<u4").tobytes()
    return header + positions.astype("<f4").tobytes() + indices.astype("<u4").tobytes()


def read_mesh_file(path):
    """Positions (nv, 3) float32 and indices (nt, 3) uint32 of a .mesh file."""
    try:
        with open(path, "rb") as f:
            data = f.read()
    except OSError as e:
        sys.exit(f"{path}: {e.strerror}")
    if len(data) < 16 or data[:8] != b"ABMESH01":
        sys.exit(f"{path}: not a .mesh file (magic {data[:8]!r})")
    nv, nt = np.frombuffer(data, "<u4", 2, 8)
    expected = 16 + 12 * int(nv) + 12 * int(nt)
    if len(data) != expected:
        sys.exit(f"{path}: {len(data)} bytes, but nv = {nv}, nt = {nt} needs {expected}")
    positions = np.frombuffer(data, "<f4", 3 * int(nv), 16).reshape(-1, 3)
    indices = np.frombuffer(data, "<u4", 3 * int(nt), 16 + 12 * int(nv)).reshape(-1, 3)
    return positions, indices


def rays_file_bytes(origins, directions):
    """The bytes of a .rays file from float32 origins and directions, both (n, 3)."""
    n = len(origins)
    header = b"ABRAYS01" + np.array([n, 0], "<u4").tobytes()
    return header + np.hstack([origins, directions]).astype("<f4").tobytes()


# --- the blobs mesh (SPEC section 3.2) -----------------------------------------------------------------------

def face_directions(n):
    """Unit vectors q of the six faces' grid points, shape (6, n+1, n+1, 3), row j then column k."""
    j, k = np.meshgrid(np.arange(n + 1), np.arange(n + 1), indexing="ij")
    a = -1.0 + (2.0 * k) / n
    b = -1.0 + (2.0 * j) / n
    one = np.ones_like(a)
    faces = [
        (one, a, b), (-one, b, a), (b, one, a),
        (a, -one, b), (a, b, one), (b, a, -one),
    ]
    p = np.array(faces, dtype=np.float64)  # (6, 3, n+1, n+1)
    px, py, pz = p[:, 0], p[:, 1], p[:, 2]
    length = np.sqrt((px * px + py * py) + pz * pz)
    return np.stack([px / length, py / length, pz / length], axis=-1)


def blobs_mesh(count=BLOB_COUNT, n=FACE_GRID):
    """Positions (float32) and indices (uint32) of the blobs mesh."""
    draws = u01(nth_outputs(BLOBS_SEED, 10 * count)).reshape(count, 10)
    ur, ux, uy, uz = (draws[:, i] for i in range(4))
    a = 2.0 * draws[:, 4:] - 1.0  # (count, 6)
    r = 3.0 + 9.0 * ur
    cx, cy, cz = 100.0 * ux, 0.6 * r + 40.0 * uy, 100.0 * uz

    q = face_directions(n)[None]  # (1, 6, n+1, n+1, 3)
    qx, qy, qz = q[..., 0], q[..., 1], q[..., 2]

    def per_blob(x):
        return x[:, None, None, None]

    a0, a1, a2, a3, a4, a5 = (per_blob(a[:, i]) for i in range(6))
    # Python evaluates a0 * qx * qy as (a0 * qx) * qy: the spec's left-to-right products.
    s = a0 * qx * qy
    s = s + a1 * qy * qz
    s = s + a2 * qz * qx
    s = s + a3 * qx * qx * qx
    s = s + a4 * qy * qy * qy
    s = s + a5 * qz * qz * qz
    rr = per_blob(r) * (1.0 + 0.25 * s)
    verts = np.stack(
        [per_blob(cx) + rr * qx, per_blob(cy) + rr * qy, per_blob(cz) + rr * qz], axis=-1
    ).astype(np.float32)
    floor = np.array([(-10, 0, -10), (110, 0, -10), (110, 0, 110), (-10, 0, 110)], np.float32)
    positions = np.vstack([floor, verts.reshape(-1, 3)])

    row = n + 1
    j, k = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    v00 = (j * row + k).ravel()
    v01, v10 = v00 + 1, v00 + row
    v11 = v10 + 1
    quad = np.stack([v00, v01, v11, v00, v11, v10], axis=-1).reshape(-1, 3)  # two triangles per quad
    bases = 4 + row * row * np.arange(6 * count)
    blob_tris = (bases[:, None, None] + quad[None]).reshape(-1, 3)
    indices = np.vstack([np.array([(0, 2, 1), (0, 3, 2)]), blob_tris]).astype(np.uint32)
    return positions, indices


# --- ray sets (SPEC section 4) -----------------------------------------------------------------------------

def mesh_bounds(positions, indices):
    """lo, hi: per-axis min and max over the float32 positions of referenced vertices, as float64."""
    used = positions[np.unique(indices)]
    return used.min(axis=0).astype(np.float64), used.max(axis=0).astype(np.float64)


def norm(x, y, z):
    return np.sqrt((x * x + y * y) + z * z)


def cross(a, b):
    return (
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    )


def primary_rays(lo, hi):
    """Origins and directions (float32, (2^20, 3)) of the pinhole camera of SPEC section 4.1."""
    lo, hi = [float(x) for x in lo], [float(x) for x in hi]
    c = [0.5 * (lo[i] + hi[i]) for i in range(3)]
    e = [hi[i] - lo[i] for i in range(3)]
    diag = norm(*np.array(e))
    eye = [c[i] + diag * EYE_OFFSET[i] for i in range(3)]
    f = np.array([c[i] - eye[i] for i in range(3)])
    w = f / norm(*f)
    u = np.array(cross(w, np.array([0.0, 1.0, 0.0])))
    u = u / norm(*u)
    v = np.array(cross(u, w))

    py, px = np.meshgrid(np.arange(IMAGE_SIZE), np.arange(IMAGE_SIZE), indexing="ij")
    px, py = px.ravel().astype(np.float64), py.ravel().astype(np.float64)
    sx = ((2.0 * (px + 0.5)) / IMAGE_SIZE - 1.0) * HALF_HEIGHT
    sy = (1.0 - (2.0 * (py + 0.5)) / IMAGE_SIZE) * HALF_HEIGHT
    d = [(w[i] + sx * u[i]) + sy * v[i] for i in range(3)]
    length = norm(*d)
    directions = np.stack([d[i] / length for i in range(3)], axis=-1).astype(np.float32)
    origins = np.broadcast_to(np.array(eye).astype(np.float32), directions.shape)
    return origins, directions


def incoherent_rays(lo, hi):
    """Origins and directions (float32, (2^20, 3)) of the random rays of SPEC section 4.2."""
    states = nth_outputs(INCOHERENT_SEED, RAY_COUNT)  # one generator per ray
    origins = np.stack(
        [lo[k] + next_u01(states) * (hi[k] - lo[k]) for k in range(3)], axis=-1
    ).astype(np.float32)

    # Rejection sampling in rounds: every ray still rejecting draws a new candidate from its own stream.
    xyz = np.zeros((RAY_COUNT, 3))
    pending = np.ones(RAY_COUNT, dtype=bool)
    while pending.any():
        x = 2.0 * next_u01(states, pending) - 1.0
        y = 2.0 * next_u01(states, pending) - 1.0
        z = 2.0 * next_u01(states, pending) - 1.0
        r2 = (x * x + y * y) + z * z
        ok = (r2 <= 1.0) & (r2 >= 1e-8)
        rows = np.flatnonzero(pending)[ok]
        xyz[rows] = np.stack([x[ok], y[ok], z[ok]], axis=-1)
        pending[rows] = False
    x, y, z = xyz[:, 0], xyz[:, 1], xyz[:, 2]
    r = np.sqrt((x * x + y * y) + z * z)
    directions = np.stack([x / r, y / r, z / r], axis=-1).astype(np.float32)
    return origins, directions


# --- command line ------------------------------------------------------------------------------------------

def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("blobs", help="write the blobs mesh (SPEC 3.2) as a .mesh file")
    p.add_argument("out", help="output .mesh file")
    p = sub.add_parser("rays", help="write a ray set (SPEC 4) for a .mesh file")
    p.add_argument("mesh", help="input .mesh file (its box defines the rays)")
    p.add_argument("set", choices=["primary", "incoherent"])
    p.add_argument("out", help="output .rays file")
    args = parser.parse_args(argv)

    if args.command == "blobs":
        data = mesh_file_bytes(*blobs_mesh())
    else:
        positions, indices = read_mesh_file(args.mesh)
        if len(indices) == 0:
            sys.exit(f"{args.mesh}: no triangles, so no bounding box")
        lo, hi = mesh_bounds(positions, indices)
        generate = primary_rays if args.set == "primary" else incoherent_rays
        data = rays_file_bytes(*generate(lo, hi))
    with open(args.out, "wb") as f:
        f.write(data)


if __name__ == "__main__":
    main()
