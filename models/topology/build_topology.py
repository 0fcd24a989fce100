#!/usr/bin/env python3
"""Build models/topology/facemesh.json: the topology of MediaPipe's 468-vertex face mesh.

Sources (both Apache-2.0, pinned by sha256 below):

* PyPI wheel ``mediapipe==0.10.14``, file
  ``mediapipe/python/solutions/face_mesh_connections.py``: ``FACEMESH_TESSELATION``
  (the mesh's edge list) and the ``FACEMESH_*`` feature edge sets.
* npm package ``@tensorflow-models/facemesh@0.0.5``, files ``dist/uv_coords.js``
  (UV of every vertex) and ``dist/keypoints.js`` (``MESH_ANNOTATIONS``).

The source files are parsed, never imported or executed (Python ``ast`` for the
MediaPipe file, regular expressions for the two small JS data files).

Usage (from the repository root):

    python models/topology/build_topology.py [--mediapipe-connections FILE]
        [--facemesh-tgz FILE] [--out FILE]

* ``--mediapipe-connections``: path to face_mesh_connections.py. Default: found in
  the installed ``mediapipe`` package of the running interpreter (located with
  importlib, not imported).
* ``--facemesh-tgz``: the npm tarball ``tensorflow-models-facemesh-0.0.5.tgz``.
  Default: ``$XDG_CACHE_HOME/caricshop/npm/`` (``~/.cache/caricshop/npm/``); when it
  is not there the script runs ``npm pack @tensorflow-models/facemesh@0.0.5`` into
  that folder. The tarball is checked against the registry's sha512 integrity.
* ``--out``: default ``facemesh.json`` next to this script.

The script is deterministic: pure Python, no randomness, fixed key order, so a rerun
on the same sources reproduces the output byte for byte. Every check listed in the
README is an assertion; the script stops with an error if one fails.
"""

import argparse
import ast
import base64
import collections
import hashlib
import io
import importlib.util
import itertools
import json
import math
import os
import re
import subprocess
import sys
import tarfile

FORMAT = "caricshop.facemesh-topology/1"
NUM_VERTICES = 468

MEDIAPIPE_VERSION = "0.10.14"
MEDIAPIPE_CONNECTIONS_PATH = "mediapipe/python/solutions/face_mesh_connections.py"
MEDIAPIPE_CONNECTIONS_SHA256 = "cc7171e44d0612db38720cb2fd2516c395992cdd7457efe341543be6f3c22d87"

NPM_PACKAGE = "@tensorflow-models/facemesh"
NPM_VERSION = "0.0.5"
NPM_TGZ_NAME = "tensorflow-models-facemesh-0.0.5.tgz"
NPM_INTEGRITY = ("sha512-5zn3QxZfMEkUEXDQ1fqjKxK63WpwikwH/SuZpGiNkRjgronkbmCqc/"
                 "UsLfAPrJjxqcyfRoO+u5fUuqhKe1wyTw==")
NPM_UV_PATH = "package/dist/uv_coords.js"
NPM_KEYPOINTS_PATH = "package/dist/keypoints.js"
NPM_PACKAGE_JSON_PATH = "package/package.json"

# The FACEMESH_* sets recorded under "sets" (the iris sets need the 478-point
# refined mesh and are left out).
SET_NAMES = [
    "FACEMESH_LIPS", "FACEMESH_LEFT_EYE", "FACEMESH_RIGHT_EYE",
    "FACEMESH_LEFT_EYEBROW", "FACEMESH_RIGHT_EYEBROW", "FACEMESH_FACE_OVAL",
    "FACEMESH_NOSE",
]

NOSE_OUTLINE = [2, 326, 327, 294, 278, 344, 440, 275, 4, 45, 220, 115, 48, 64, 98, 97]
MIDLINE_TOP = 10
MIDLINE_BOTTOM = 152

WINDING = (
    "Every triangle [a,b,c] has cross = (u_b-u_a)*(v_c-v_a) - (v_b-v_a)*(u_c-u_a) < 0 "
    "in the raw UV numbers, i.e. it is counter-clockwise when drawn with u to the "
    "right and v down (image coordinates, v = 0 at the top of the forehead), which "
    "is the winding it has in a photo's pixel coordinates (x right, y down) of a "
    "frontal face; this is also the winding of the triangles as MediaPipe lists them. "
    "Every closed curve is clockwise when drawn with u right and v down, i.e. its "
    "shoelace sum S = sum(u_i*v_(i+1) - u_(i+1)*v_i) > 0 in raw UV numbers."
)


class CheckError(Exception):
    pass


def check(cond, msg):
    if not cond:
        raise CheckError(msg)


def sha256_bytes(data):
    return hashlib.sha256(data).hexdigest()


# ----------------------------------------------------------------------------- inputs

def find_mediapipe_connections():
    spec = importlib.util.find_spec("mediapipe")
    if spec is None or not spec.submodule_search_locations:
        sys.exit("mediapipe is not installed in this interpreter; pass --mediapipe-connections")
    root = list(spec.submodule_search_locations)[0]
    return os.path.join(root, "python", "solutions", "face_mesh_connections.py")


def cache_dir():
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(base, "caricshop", "npm")


def npm_integrity(data):
    return "sha512-" + base64.b64encode(hashlib.sha512(data).digest()).decode("ascii")


def get_facemesh_tgz(path):
    if path is None:
        d = cache_dir()
        path = os.path.join(d, NPM_TGZ_NAME)
        if not os.path.exists(path):
            os.makedirs(d, exist_ok=True)
            print(f"fetching {NPM_PACKAGE}@{NPM_VERSION} with npm pack into {d}", file=sys.stderr)
            subprocess.run(["npm", "pack", "--loglevel=error", f"{NPM_PACKAGE}@{NPM_VERSION}",
                            "--pack-destination", d],
                           check=True, stdout=subprocess.DEVNULL, cwd=d)
    with open(path, "rb") as f:
        data = f.read()
    got = npm_integrity(data)
    check(got == NPM_INTEGRITY, f"{path}: integrity {got} != registry's {NPM_INTEGRITY}")
    return data


def read_tgz_members(tgz_bytes, names):
    out = {}
    with tarfile.open(fileobj=io.BytesIO(tgz_bytes), mode="r:gz") as tf:
        for name in names:
            out[name] = tf.extractfile(name).read()
    return out


def parse_mediapipe_sets(src):
    """All module-level NAME = frozenset([...literal pairs...]) assignments."""
    tree = ast.parse(src)
    sets = {}
    for node in tree.body:
        if not isinstance(node, ast.Assign) or len(node.targets) != 1:
            continue
        target, value = node.targets[0], node.value
        if (isinstance(target, ast.Name) and isinstance(value, ast.Call)
                and isinstance(value.func, ast.Name) and value.func.id == "frozenset"
                and len(value.args) == 1 and isinstance(value.args[0], ast.List)):
            sets[target.id] = [tuple(p) for p in ast.literal_eval(value.args[0])]
    return sets


def parse_uv(js):
    m = re.search(r"UV_COORDS\s*=\s*(\[.*?\])\s*;", js, re.S)
    check(m is not None, "UV_COORDS not found in uv_coords.js")
    uv = json.loads(m.group(1))
    check(len(uv) == NUM_VERTICES and all(len(p) == 2 for p in uv), "UV_COORDS is not 468 x 2")
    return [[float(p[0]), float(p[1])] for p in uv]


def parse_annotations(js):
    m = re.search(r"MESH_ANNOTATIONS\s*=\s*\{(.*?)\}\s*;", js, re.S)
    check(m is not None, "MESH_ANNOTATIONS not found in keypoints.js")
    body = m.group(1)
    ann = collections.OrderedDict()
    for km in re.finditer(r"(\w+)\s*:\s*\[([^\]]*)\]", body):
        ann[km.group(1)] = [int(x) for x in km.group(2).replace("\n", " ").split(",") if x.strip()]
    # Everything in the body must have been consumed by the key: [list] entries.
    rest = re.sub(r"(\w+)\s*:\s*\[([^\]]*)\]", "", body).replace(",", "").strip()
    check(rest == "", f"unparsed text in MESH_ANNOTATIONS: {rest[:80]!r}")
    return ann


# ----------------------------------------------------------------------------- geometry

def cross(uv, t):
    (ua, va), (ub, vb), (uc, vc) = uv[t[0]], uv[t[1]], uv[t[2]]
    return (ub - ua) * (vc - va) - (vb - va) * (uc - ua)


def shoelace(uv, loop):
    s = 0.0
    n = len(loop)
    for i in range(n):
        (u0, v0), (u1, v1) = uv[loop[i]], uv[loop[(i + 1) % n]]
        s += u0 * v1 - u1 * v0
    return s


def ekey(a, b):
    return (a, b) if a < b else (b, a)


# ----------------------------------------------------------------------------- build

def build(conn_src, uv_js, kp_js, sources):
    checks = collections.OrderedDict()
    mp_sets = parse_mediapipe_sets(conn_src)
    uv = parse_uv(uv_js)
    ann = parse_annotations(kp_js)

    # --- edges
    tess = mp_sets["FACEMESH_TESSELATION"]
    edges = sorted(set(ekey(a, b) for a, b in tess))
    edge_set = set(edges)
    verts = sorted(set(itertools.chain.from_iterable(edges)))
    check(len(edges) == 1322, f"{len(edges)} edges, expected 1322")
    check(verts == list(range(NUM_VERTICES)), "edges do not cover vertices 0..467")
    adj = collections.defaultdict(set)
    for a, b in edges:
        adj[a].add(b)
        adj[b].add(a)

    def is_edge(a, b):
        return ekey(a, b) in edge_set

    # --- three-cycles, and the two that are not faces
    cycles = set()
    for a, b in edges:
        for c in adj[a] & adj[b]:
            cycles.add(tuple(sorted((a, b, c))))
    check(len(cycles) == 854, f"{len(cycles)} three-cycles, expected 854")
    ecount = collections.Counter()
    for t in cycles:
        for a, b in itertools.combinations(t, 2):
            ecount[(a, b)] += 1
    non_faces = sorted(t for t in cycles
                       if all(ecount[e] == 3 for e in itertools.combinations(t, 2)))
    check(len(non_faces) == 2, f"non-face three-cycles: {non_faces}")
    faces = sorted(cycles - set(non_faces))
    check(len(faces) == 852, f"{len(faces)} faces")
    fcount = collections.Counter()
    for t in faces:
        for e in itertools.combinations(t, 2):
            fcount[e] += 1
    check(set(fcount) == edge_set, "some edge lies in no triangle")
    check(set(fcount.values()) <= {1, 2}, "an edge lies in more than two triangles")
    euler = NUM_VERTICES - len(edges) + len(faces)
    check(euler == -2, f"V-E+F = {euler}")
    checks["three_cycles"] = len(cycles)
    checks["non_face_three_cycles_dropped"] = [list(t) for t in non_faces]
    checks["euler_characteristic"] = euler
    checks["edges_in_one_triangle"] = sum(1 for c in fcount.values() if c == 1)
    checks["edges_in_two_triangles"] = sum(1 for c in fcount.values() if c == 2)

    # --- consistent orientation by propagation across shared edges
    edge_faces = collections.defaultdict(list)
    for i, t in enumerate(faces):
        for e in itertools.combinations(t, 2):
            edge_faces[e].append(i)
    oriented = [None] * len(faces)

    def directed(t):
        return [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])]

    components = 0
    for start in range(len(faces)):
        if oriented[start] is not None:
            continue
        components += 1
        oriented[start] = faces[start]
        queue = collections.deque([start])
        while queue:
            i = queue.popleft()
            for a, b in directed(oriented[i]):
                for j in edge_faces[ekey(a, b)]:
                    if j == i:
                        continue
                    t = faces[j]
                    # neighbour must run the shared edge as b -> a
                    want = t if (b, a) in directed(t) else (t[0], t[2], t[1])
                    if oriented[j] is None:
                        oriented[j] = want
                        queue.append(j)
                    else:
                        check(tuple(oriented[j]) == tuple(want), "mesh is not orientable")
    check(components == 1, f"{components} connected components of triangles")
    dir_count = collections.Counter(e for t in oriented for e in directed(t))
    check(all(c == 1 for c in dir_count.values()), "a directed edge is used twice")
    # global sign: negative cross in raw UV (CCW with v down)
    neg = sum(1 for t in oriented if cross(uv, t) < 0)
    if neg < len(oriented) - neg:
        oriented = [(t[0], t[2], t[1]) for t in oriented]
    crosses = [cross(uv, t) for t in oriented]
    check(all(c < 0 for c in crosses), "triangles do not all have the same UV winding")
    checks["uv_cross_all_negative"] = True
    checks["uv_cross_range"] = [round(min(crosses), 9), round(max(crosses), 9)]
    # cross-check with MediaPipe's own listing: the tessellation list is 852 runs of
    # three directed edges a->b, b->c, c->a.
    mp_tris = []
    for k in range(0, len(tess), 3):
        (a, b), (b2, c), (c2, a2) = tess[k:k + 3]
        check(b == b2 and c == c2 and a == a2, "tessellation list is not in triangle runs")
        mp_tris.append((a, b, c))

    def canon(t):
        k = t.index(min(t))
        return tuple(t[k:] + t[:k])

    triangles = sorted(canon(tuple(t)) for t in oriented)
    check(sorted(canon(t) for t in mp_tris) == triangles,
          "triangles differ from MediaPipe's triangle runs (set or winding)")
    checks["same_triangles_and_winding_as_mediapipe_listing"] = True

    # --- boundary loops
    bedges = [e for e, c in fcount.items() if c == 1]
    bdir = {}
    for t in triangles:
        for a, b in directed(t):
            if fcount[ekey(a, b)] == 1:
                check(a not in bdir, f"boundary vertex {a} is pinched")
                bdir[a] = b
    check(len(bdir) == len(bedges), "boundary is not a union of simple loops")
    loops = []
    seen = set()
    for s in sorted(bdir):
        if s in seen:
            continue
        loop = [s]
        seen.add(s)
        v = bdir[s]
        while v != s:
            loop.append(v)
            seen.add(v)
            v = bdir[v]
        loops.append(loop)
    sizes = sorted(len(l) for l in loops)
    check(sizes == [16, 16, 20, 36], f"boundary loop sizes {sizes}")
    checks["boundary_loop_sizes"] = sizes

    # --- mirror
    mirror = []
    residual = 0.0
    for i, (u, v) in enumerate(uv):
        mu = 1.0 - u
        best, bestd = None, None
        for j, (u2, v2) in enumerate(uv):
            d = (u2 - mu) ** 2 + (v2 - v) ** 2
            if bestd is None or d < bestd:
                best, bestd = j, d
        mirror.append(best)
        residual = max(residual, math.sqrt(bestd))
    check(all(mirror[mirror[i]] == i for i in range(NUM_VERTICES)), "mirror is not an involution")
    self_mirror = [i for i in range(NUM_VERTICES) if mirror[i] == i]
    for i in self_mirror:
        check(abs(uv[i][0] - 0.5) < 1e-3, f"self-mirror vertex {i} is off the midline")
    check(all(abs(uv[i][0] - 0.5) >= 1e-3 for i in range(NUM_VERTICES) if mirror[i] != i),
          "a vertex on the midline has a different mirror")
    # The connectivity is not exactly symmetric: a few quads have their diagonal on
    # the other side of the face flipped. Find them and check that is all it is.
    asym = sorted(e for e in edges if ekey(mirror[e[0]], mirror[e[1]]) not in edge_set)
    tri_set = set(triangles)
    asym_tris = [t for t in triangles
                 if canon((mirror[t[0]], mirror[t[2]], mirror[t[1]])) not in tri_set]
    check(len(asym_tris) == 2 * len(asym), "mirror asymmetry is not just flipped diagonals")
    for a, b in asym:
        quad = [t for t in triangles if a in t and b in t]
        check(len(quad) == 2, f"asymmetric edge {a}-{b} is on the boundary")
        (c,) = set(quad[0]) - {a, b}
        (d,) = set(quad[1]) - {a, b}
        check(ekey(mirror[c], mirror[d]) in edge_set,
              f"mirror of quad around {a}-{b} does not have the flipped diagonal")
    check(len(asym) == 6, f"{len(asym)} mirror-asymmetric edges")
    margin = None
    for i, (u, v) in enumerate(uv):
        ds = sorted((u2 - (1.0 - u)) ** 2 + (v2 - v) ** 2 for (u2, v2) in uv)
        r = math.sqrt(ds[1]) / max(math.sqrt(ds[0]), 1e-12)
        margin = r if margin is None else min(margin, r)
    checks["mirror_involution"] = True
    checks["mirror_max_residual_uv"] = round(residual, 9)
    checks["mirror_min_second_to_first_nearest_ratio"] = round(margin, 3)
    checks["mirror_asymmetric_edges"] = [list(e) for e in asym]
    checks["mirror_asymmetric_edges_note"] = (
        "edges whose mirror image is not an edge: the three mirrored quad pairs whose "
        "diagonals are flipped; every other edge and triangle maps onto its mirror")
    checks["self_mirror_vertices"] = len(self_mirror)

    # --- midline: chains of mesh edges through the self-mirror vertices
    mset = set(self_mirror)
    madj = {v: sorted(w for w in adj[v] if w in mset) for v in self_mirror}
    check(all(len(n) <= 2 for n in madj.values()), "midline edges branch")
    chains = []
    seen = set()
    ends = [v for v in self_mirror if len(madj[v]) <= 1]
    # order the chains from the top of the forehead (smallest v) down
    ends.sort(key=lambda v: (uv[v][1], v))
    for e in ends:
        if e in seen:
            continue
        chain = [e]
        seen.add(e)
        while True:
            nxt = [w for w in madj[chain[-1]] if w not in seen]
            if not nxt:
                break
            chain.append(nxt[0])
            seen.add(nxt[0])
        if uv[chain[0]][1] > uv[chain[-1]][1]:
            chain.reverse()
        chains.append(chain)
    check(seen == mset, "a midline vertex lies on a cycle")
    chains.sort(key=lambda c: uv[c[0]][1])
    check(chains[0][0] == MIDLINE_TOP and chains[-1][-1] == MIDLINE_BOTTOM,
          f"midline does not run from {MIDLINE_TOP} to {MIDLINE_BOTTOM}: {chains}")
    midline_vertices = [v for c in chains for v in c]
    vs = [uv[v][1] for v in midline_vertices]
    check(all(a < b for a, b in zip(vs, vs[1:])), "midline is not monotone in v")
    gaps = [[a, b] for a, b in zip(midline_vertices, midline_vertices[1:]) if not is_edge(a, b)]
    check(len(chains) == len(gaps) + 1, "midline chain/gap bookkeeping")
    inner_lips_loop = None
    for l in loops:
        if len(l) == 20:
            inner_lips_loop = set(l)
    for a, b in gaps:
        check(a in inner_lips_loop and b in inner_lips_loop,
              f"midline gap {a}-{b} is not across the inner-lips hole")
    midline = collections.OrderedDict()
    midline["vertices"] = midline_vertices
    midline["chains"] = chains
    midline["non_edge_pairs"] = gaps
    midline["note"] = (
        "All vertices that are their own mirror, ordered from the top of the forehead "
        f"({MIDLINE_TOP}) to the chin ({MIDLINE_BOTTOM}). Consecutive pairs are mesh "
        "edges except those in non_edge_pairs, which cross the inner-lips hole (mouth "
        "opening); 'chains' is the same list split at those gaps, each chain a path of "
        "mesh edges.")

    # --- feature curves
    A = ann
    curves = collections.OrderedDict()
    notes = {}
    curves_src = collections.OrderedDict()
    curves_src["silhouette"] = list(A["silhouette"])
    for side, S in (("right", "right"), ("left", "left")):
        up, lo = A[f"{S}EyeUpper0"], A[f"{S}EyeLower0"]
        # Lower0 runs corner .. corner; Upper0 holds the lid between the corners.
        check(is_edge(lo[0], up[0]) and is_edge(up[-1], lo[-1]), f"{side} eye corners")
        curves_src[f"{side}_eye"] = [lo[0]] + up + lo[-1:] + lo[-2:0:-1]
    for side, S in (("right", "right"), ("left", "left")):
        up, lo = A[f"{S}EyebrowUpper"], A[f"{S}EyebrowLower"]
        fm = mp_sets[f"FACEMESH_{side.upper()}_EYEBROW"]
        fm_verts = set(itertools.chain.from_iterable(fm))
        # Upper runs lateral tail .. medial end and then on down to the nose bridge
        # (its last vertex); Lower starts below the lateral tail (its first vertex)
        # and ends medially. Close the loop with mesh edges: drop upper[-1] and
        # lower[0], join upper[-2] -> lower[-1] and lower[1] -> upper[0].
        check(not is_edge(up[-1], lo[-1]) and not is_edge(lo[0], up[0]),
              f"{side} eyebrow ends unexpectedly adjacent")
        check(is_edge(up[-2], lo[-1]) and is_edge(lo[1], up[0]), f"{side} eyebrow joins")
        loop = up[:-1] + lo[:0:-1]
        check(fm_verts <= set(loop), f"{side} eyebrow loop misses FACEMESH vertices")
        loop_edges = {ekey(a, b) for a, b in zip(loop, loop[1:] + loop[:1])}
        check({ekey(a, b) for a, b in fm} <= loop_edges,
              f"{side} eyebrow loop misses FACEMESH edges")
        curves_src[f"{side}_eyebrow"] = loop
        notes[f"{side}_eyebrow"] = (
            f"{S}EyebrowUpper without its last vertex {up[-1]} (it runs off the brow "
            f"towards the nose bridge) + {S}EyebrowLower reversed without its first "
            f"vertex {lo[0]} (below the brow's lateral tail); joined by mesh edges "
            f"{up[-2]}-{lo[-1]} and {lo[1]}-{up[0]}. Contains every vertex and edge of "
            f"FACEMESH_{side.upper()}_EYEBROW.")
    # nose outline: the closed loop of FACEMESH_NOSE
    nose_edges = {ekey(a, b) for a, b in mp_sets["FACEMESH_NOSE"]}
    nadj = collections.defaultdict(set)
    for a, b in nose_edges:
        nadj[a].add(b)
        nadj[b].add(a)
    check(all(len(nadj[v] & set(NOSE_OUTLINE)) == 2 for v in NOSE_OUTLINE),
          "nose outline is not a 2-regular cycle of FACEMESH_NOSE")
    outline_edges = {ekey(a, b) for a, b in zip(NOSE_OUTLINE, NOSE_OUTLINE[1:] + NOSE_OUTLINE[:1])}
    check(outline_edges <= nose_edges, "nose outline pair not in FACEMESH_NOSE")
    bridge = nose_edges - outline_edges
    bverts = set(itertools.chain.from_iterable(bridge))
    # the rest of FACEMESH_NOSE is the bridge path 168-6-197-195-5-4 and the
    # columella path 4-1-19-94-2, both along the midline
    check(bverts <= mset, "non-outline FACEMESH_NOSE edges leave the midline")
    curves_src["nose"] = list(NOSE_OUTLINE)
    notes["nose"] = ("Outline cycle of FACEMESH_NOSE; its other edges (" +
                     ", ".join(f"{a}-{b}" for a, b in sorted(bridge)) +
                     ") run along the midline (bridge and columella).")
    uo, lo_ = A["lipsUpperOuter"], A["lipsLowerOuter"]
    check(uo[-1] == lo_[-1] and is_edge(uo[0], lo_[0]), "outer lips ends")
    curves_src["lips_outer"] = uo + lo_[-2::-1]
    ui, li = A["lipsUpperInner"], A["lipsLowerInner"]
    check(ui[0] == li[0] and ui[-1] == li[-1], "inner lips ends")
    curves_src["lips_inner"] = ui + li[-2:0:-1]

    all_edges_ok = True
    for name, loop in curves_src.items():
        check(len(set(loop)) == len(loop), f"{name} repeats a vertex")
        if shoelace(uv, loop) < 0:
            loop = [loop[0]] + loop[:0:-1]
        area = shoelace(uv, loop)
        check(area > 0, f"{name} orientation")
        non_edges = [[a, b] for a, b in zip(loop, loop[1:] + loop[:1]) if not is_edge(a, b)]
        if non_edges:
            all_edges_ok = False
        c = collections.OrderedDict()
        c["closed"] = True
        c["vertices"] = loop
        c["non_edge_pairs"] = non_edges
        if name in notes:
            c["note"] = notes[name]
        curves[name] = c

    # curve-level checks against the other sources
    check(sorted(curves["silhouette"]["vertices"]) == sorted(
        set(itertools.chain.from_iterable(mp_sets["FACEMESH_FACE_OVAL"]))), "silhouette != FACE_OVAL")
    outer_loop = [l for l in loops if len(l) == 36][0]
    check(set(outer_loop) == set(curves["silhouette"]["vertices"]), "silhouette != outer boundary")
    check(curves["silhouette"]["vertices"] == A["silhouette"], "silhouette order != annotation")
    check(set(curves["lips_inner"]["vertices"]) == inner_lips_loop, "lips_inner != inner-lips hole")
    for side in ("right", "left"):
        ev = set(curves[f"{side}_eye"]["vertices"])
        check(ev == set(itertools.chain.from_iterable(mp_sets[f"FACEMESH_{side.upper()}_EYE"])),
              f"{side}_eye != FACEMESH_{side.upper()}_EYE")
        check(any(set(l) == ev for l in loops if len(l) == 16), f"{side}_eye is not a hole")
    lips_set = set(itertools.chain.from_iterable(mp_sets["FACEMESH_LIPS"]))
    check(set(curves["lips_outer"]["vertices"]) | set(curves["lips_inner"]["vertices"]) == lips_set,
          "lips curves != FACEMESH_LIPS")
    for name, other in (("right_eye", "left_eye"), ("right_eyebrow", "left_eyebrow")):
        check({mirror[v] for v in curves[name]["vertices"]} == set(curves[other]["vertices"]),
              f"mirror({name}) != {other}")
    for name in ("silhouette", "nose", "lips_outer", "lips_inner"):
        vs_ = curves[name]["vertices"]
        check({mirror[v] for v in vs_} == set(vs_), f"{name} is not mirror-symmetric")
    # subject's left is on the image's right (u > 0.5)
    check(all(uv[v][0] > 0.5 for k in ("left_eye", "left_eyebrow") for v in curves[k]["vertices"]),
          "left features are not at u > 0.5")
    check(all(uv[v][0] < 0.5 for k in ("right_eye", "right_eyebrow") for v in curves[k]["vertices"]),
          "right features are not at u < 0.5")
    check(uv[MIDLINE_TOP][1] < uv[MIDLINE_BOTTOM][1], "v does not grow downwards")
    checks["all_curve_pairs_are_mesh_edges"] = all_edges_ok
    checks["curves_orientation"] = "clockwise with v down (shoelace S > 0)"

    sets_out = collections.OrderedDict()
    for name in SET_NAMES:
        sets_out[name] = sorted(set(itertools.chain.from_iterable(mp_sets[name])))

    out = collections.OrderedDict()
    out["format"] = FORMAT
    out["num_vertices"] = NUM_VERTICES
    out["winding"] = WINDING
    out["uv_convention"] = (
        "uv[i] = [u, v] of vertex i from tfjs-models facemesh UV_COORDS, in [0,1]: u grows "
        "to the image's right (towards the subject's left), v grows downwards (v = 0 at "
        f"the top: v ranges {min(p[1] for p in uv):.3f}..{max(p[1] for p in uv):.3f}, forehead "
        f"vertex {MIDLINE_TOP} has v = {uv[MIDLINE_TOP][1]:.3f}, chin vertex {MIDLINE_BOTTOM} has "
        f"v = {uv[MIDLINE_BOTTOM][1]:.3f}). The face is seen from the front, as in a photo, "
        "not mirrored.")
    out["sources"] = sources
    out["checks"] = checks
    out["triangles"] = [list(t) for t in triangles]
    out["uv"] = uv
    out["mirror"] = mirror
    out["midline"] = midline
    out["curves"] = curves
    out["sets"] = sets_out
    out["annotations"] = A
    return out


# ----------------------------------------------------------------------------- output

def dump(obj, indent=0):
    """JSON with one line per row: lists of scalars inline, other containers expanded."""
    pad = "  " * indent
    pad1 = "  " * (indent + 1)
    if isinstance(obj, dict):
        if not obj:
            return "{}"
        items = [f"{pad1}{json.dumps(k)}: {dump(v, indent + 1)}" for k, v in obj.items()]
        return "{\n" + ",\n".join(items) + "\n" + pad + "}"
    if isinstance(obj, list):
        if all(not isinstance(x, (list, dict)) for x in obj):
            return json.dumps(obj, separators=(",", ":"))
        items = [pad1 + dump(x, indent + 1) for x in obj]
        return "[\n" + ",\n".join(items) + "\n" + pad + "]"
    return json.dumps(obj)


def main():
    here = os.path.dirname(os.path.abspath(__file__))
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--mediapipe-connections", help="path to mediapipe's face_mesh_connections.py")
    ap.add_argument("--facemesh-tgz", help="path to tensorflow-models-facemesh-0.0.5.tgz")
    ap.add_argument("--out", default=os.path.join(here, "facemesh.json"))
    args = ap.parse_args()

    conn_path = args.mediapipe_connections or find_mediapipe_connections()
    with open(conn_path, "rb") as f:
        conn_bytes = f.read()
    check(sha256_bytes(conn_bytes) == MEDIAPIPE_CONNECTIONS_SHA256,
          f"{conn_path}: sha256 differs from mediapipe {MEDIAPIPE_VERSION}'s")
    tgz = get_facemesh_tgz(args.facemesh_tgz)
    members = read_tgz_members(tgz, [NPM_UV_PATH, NPM_KEYPOINTS_PATH, NPM_PACKAGE_JSON_PATH])
    pkg = json.loads(members[NPM_PACKAGE_JSON_PATH])
    check(pkg["name"] == NPM_PACKAGE and pkg["version"] == NPM_VERSION, "wrong npm package")

    sources = [
        collections.OrderedDict([
            ("package", "mediapipe"), ("registry", "PyPI"), ("version", MEDIAPIPE_VERSION),
            ("license", "Apache-2.0"),
            ("files", [collections.OrderedDict([
                ("path", MEDIAPIPE_CONNECTIONS_PATH),
                ("sha256", MEDIAPIPE_CONNECTIONS_SHA256),
                ("used", "FACEMESH_TESSELATION, FACEMESH_* sets")])]),
        ]),
        collections.OrderedDict([
            ("package", NPM_PACKAGE), ("registry", "npm"), ("version", NPM_VERSION),
            ("license", pkg.get("license")), ("tarball_integrity", NPM_INTEGRITY),
            ("files", [
                collections.OrderedDict([
                    ("path", NPM_UV_PATH), ("sha256", sha256_bytes(members[NPM_UV_PATH])),
                    ("used", "UV_COORDS")]),
                collections.OrderedDict([
                    ("path", NPM_KEYPOINTS_PATH),
                    ("sha256", sha256_bytes(members[NPM_KEYPOINTS_PATH])),
                    ("used", "MESH_ANNOTATIONS")]),
            ]),
        ]),
    ]
    out = build(conn_bytes.decode("utf-8"), members[NPM_UV_PATH].decode("utf-8"),
                members[NPM_KEYPOINTS_PATH].decode("utf-8"), sources)
    text = dump(out) + "\n"
    with open(args.out, "w", encoding="utf-8", newline="\n") as f:
        f.write(text)
    c = out["checks"]
    print(f"wrote {args.out} ({len(text.encode())} bytes)")
    for k, v in c.items():
        print(f"  {k}: {v}")


if __name__ == "__main__":
    try:
        main()
    except CheckError as e:
        sys.exit(f"check failed: {e}")
