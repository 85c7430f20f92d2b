"""Triangle meshes of a swept surface and the files they are written to (PLY, STL, OBJ, CSV points, PNG view).

Every feature of a ``SweptSurface`` is a (position x sample) grid; consecutive positions and consecutive
samples form quads, split into two triangles, where all four corners are valid samples.  A quad with a side
more than ``max_edge_factor`` times the feature's median side in the same direction (along the samples,
across positions) is dropped: it would bridge a gap (a branch jumping between positions).  Every triangle and vertex carries the
code of its feature (``cylinder.FEATURES``).

Files, all written through ``fileio.atomic_output``:
* PLY (binary little-endian): vertex x y z (double), red green blue (uchar), feature (uchar), position
  (int, index of the discrete position); face vertex_indices (uchar count, int indices), feature (uchar).
* STL (binary): one facet per triangle (float32), the 16-bit attribute word holds the feature code.
* OBJ: ``v x y z r g b`` (colour as 0..1, read by MeshLab and others), one group ``g <feature>`` per feature.
* CSV points: position, u, feature, x, y, z of every valid sample (i, j, feature, x, y, z on a grid).

Two-parameter surfaces (``tensor.GridSweptSurface``) have a few points per grid position (roots in order,
"slots"); each slot is meshed over the (i, j) grid of positions the same way.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import OutputError
from ..fileio import atomic_output
from .model import FEATURE_RGB, FEATURES


@dataclass(frozen=True)
class TriangleMesh:
    """vertices (nv, 3), faces (nf, 3) int, face_feature (nf,) uint8, vertex_feature (nv,) uint8, vertex_position (nv,) int."""

    vertices: np.ndarray
    faces: np.ndarray
    face_feature: np.ndarray
    vertex_feature: np.ndarray
    vertex_position: np.ndarray

    @property
    def n_faces(self) -> int:
        return int(self.faces.shape[0])


def grid_triangles(points: np.ndarray, valid: np.ndarray, closed: bool = False, strips: int = 1,
                   max_edge_factor: float = 8.0, joins: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Triangles over a (m, n) grid of points (m, n, 3): (flat vertex indices into the grid (k, 3), used mask).

    Quads (i, j), (i, j+1), (i+1, j+1), (i+1, j) with four valid corners; ``closed`` joins the last sample to
    the first; ``strips`` splits the sample axis into unconnected strips; ``joins`` (m - 1, strips) bool, if
    given, says which strips continue from row i to row i + 1 (False: a change of topology, not bridged).
    """
    m, n = valid.shape
    if m < 2 or n < 2:
        return np.zeros((0, 3), dtype=np.int64), valid
    per = n // strips
    cols = []
    for s in range(strips):
        j = np.arange(s * per, (s + 1) * per)
        a, b = j[:-1], j[1:]
        if closed:
            a, b = np.append(a, j[-1]), np.append(b, j[0])
        cols.append(np.stack((a, b), axis=1))
    cols = np.concatenate(cols)
    i = np.arange(m - 1)
    ii = np.repeat(i, cols.shape[0])
    ja = np.tile(cols[:, 0], m - 1)
    jb = np.tile(cols[:, 1], m - 1)
    c00, c01, c11, c10 = ii * n + ja, ii * n + jb, (ii + 1) * n + jb, (ii + 1) * n + ja
    vflat = valid.reshape(-1)
    ok = vflat[c00] & vflat[c01] & vflat[c11] & vflat[c10]
    if joins is not None:
        ok &= np.asarray(joins, dtype=bool)[ii, np.minimum(ja // per, strips - 1)]
    c00, c01, c11, c10 = c00[ok], c01[ok], c11[ok], c10[ok]
    pflat = points.reshape(-1, 3)
    if c00.size:
        keep = np.ones(c00.size, dtype=bool)
        # sides along the samples and sides across positions are compared with their own medians
        for pairs in (((c00, c01), (c10, c11)), ((c00, c10), (c01, c11))):
            sides = np.stack([np.linalg.norm(pflat[a] - pflat[b], axis=-1) for a, b in pairs], axis=1)
            keep &= np.max(sides, axis=1) <= max_edge_factor * max(float(np.median(sides)), 1e-300)
        c00, c01, c11, c10 = c00[keep], c01[keep], c11[keep], c10[keep]
    tris = np.concatenate((np.stack((c00, c01, c11), axis=1), np.stack((c00, c11, c10), axis=1)))
    return tris, vflat


def _feature_grids(feat):
    """(points (a, b, 3), valid (a, b), closed, strips, joins) grids of a feature: one for a one-parameter ``Feature``
    (positions x samples), one per root slot for a two-parameter ``GridFeature`` ((i, j) grid)."""
    if feat.points.ndim == 3:
        yield feat.points, feat.valid, feat.closed, feat.strips, getattr(feat, "joins", None)
        return
    for k in range(feat.points.shape[2]):
        yield feat.points[:, :, k], feat.valid[:, :, k], False, 1, None


def build_mesh(surface, max_edge_factor: float = 8.0) -> TriangleMesh:
    """One triangle mesh of all features of ``surface``; vertices are the valid samples used by a triangle.

    ``vertex_position`` is the discrete position of each vertex (flat index i * M_j + j on a grid).
    """
    verts, faces, ffeat, vfeat, vpos = [], [], [], [], []
    offset = 0
    for feat in surface.features.values():
        for points, valid, closed, strips, joins in _feature_grids(feat):
            m, n = valid.shape
            tris, _ = grid_triangles(points, valid, closed, strips, max_edge_factor, joins)
            if tris.shape[0] == 0:
                continue
            used = np.unique(tris)
            remap = np.full(m * n, -1, dtype=np.int64)
            remap[used] = np.arange(used.size) + offset
            verts.append(points.reshape(-1, 3)[used])
            faces.append(remap[tris])
            ffeat.append(np.full(tris.shape[0], feat.code, dtype=np.uint8))
            vfeat.append(np.full(used.size, feat.code, dtype=np.uint8))
            # one-parameter: the row is the position; grid: the flat (i, j) index
            vpos.append((used // n if feat.points.ndim == 3 else used).astype(np.int64))
            offset += used.size
    if not verts:
        return TriangleMesh(np.zeros((0, 3)), np.zeros((0, 3), np.int64), np.zeros(0, np.uint8),
                            np.zeros(0, np.uint8), np.zeros(0, np.int64))
    return TriangleMesh(np.concatenate(verts), np.concatenate(faces), np.concatenate(ffeat),
                        np.concatenate(vfeat), np.concatenate(vpos))


def _rgb(codes: np.ndarray) -> np.ndarray:
    table = np.array([FEATURE_RGB[name] for name in FEATURES], dtype=np.uint8)
    return table[codes]


def ply_bytes(mesh: TriangleMesh, comment: str = "") -> bytes:
    """Binary little-endian PLY of ``mesh`` (module docstring for the properties)."""
    nv, nf = mesh.vertices.shape[0], mesh.faces.shape[0]
    header = ["ply", "format binary_little_endian 1.0"]
    for line in comment.splitlines():
        header.append("comment " + line)
    header.append("comment feature codes: " + " ".join(f"{i}={n}" for i, n in enumerate(FEATURES)))
    header += [f"element vertex {nv}", "property double x", "property double y", "property double z",
               "property uchar red", "property uchar green", "property uchar blue", "property uchar feature",
               "property int position", f"element face {nf}", "property list uchar int vertex_indices",
               "property uchar feature", "end_header"]
    vdt = np.dtype([("x", "<f8"), ("y", "<f8"), ("z", "<f8"), ("r", "u1"), ("g", "u1"), ("b", "u1"),
                    ("feature", "u1"), ("position", "<i4")])
    v = np.empty(nv, dtype=vdt)
    v["x"], v["y"], v["z"] = mesh.vertices.T
    rgb = _rgb(mesh.vertex_feature)
    v["r"], v["g"], v["b"] = rgb.T
    v["feature"] = mesh.vertex_feature
    v["position"] = mesh.vertex_position
    fdt = np.dtype([("n", "u1"), ("i", "<i4", (3,)), ("feature", "u1")])
    f = np.empty(nf, dtype=fdt)
    f["n"] = 3
    f["i"] = mesh.faces
    f["feature"] = mesh.face_feature
    return ("\n".join(header) + "\n").encode("ascii") + v.tobytes() + f.tobytes()


def stl_bytes(mesh: TriangleMesh, title: str = "cncmotion swept surface") -> bytes:
    """Binary STL: 80-byte header, facet count, facets with normals; attribute word = feature code."""
    tri = mesh.vertices[mesh.faces]
    nrm = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    ln = np.linalg.norm(nrm, axis=1, keepdims=True)
    nrm = np.where(ln > 0, nrm / np.where(ln > 0, ln, 1.0), 0.0)
    dt = np.dtype([("n", "<f4", (3,)), ("v", "<f4", (3, 3)), ("attr", "<u2")])
    rec = np.empty(tri.shape[0], dtype=dt)
    rec["n"] = nrm
    rec["v"] = tri
    rec["attr"] = mesh.face_feature
    head = title.encode("ascii", "replace")[:80].ljust(80, b" ")
    return head + np.uint32(tri.shape[0]).tobytes() + rec.tobytes()


def obj_text(mesh: TriangleMesh, comment: str = "") -> str:
    """Wavefront OBJ with per-vertex colours and one group per feature."""
    lines = [f"# {c}" for c in comment.splitlines()]
    rgb = _rgb(mesh.vertex_feature) / 255.0
    vv = np.concatenate((mesh.vertices, rgb), axis=1)
    lines += ["v " + " ".join(f"{x:.10g}" for x in row) for row in vv]
    for code, name in enumerate(FEATURES):
        sel = mesh.faces[mesh.face_feature == code] + 1
        if sel.size == 0:
            continue
        lines.append(f"g {name}")
        lines += [f"f {a} {b} {c}" for a, b, c in sel]
    return "\n".join(lines) + "\n"


def points_csv(surface) -> str:
    """CSV of every valid sample: position, u, feature, x, y, z (one-parameter) or i, j, feature, x, y, z (grid)."""
    pts, codes, pos = surface.point_set()
    names = np.array(FEATURES)[codes] if codes.size else np.zeros(0, dtype=str)
    if hasattr(surface.motion, "u"):
        u = surface.motion.u[pos] if pos.size else np.zeros(0)
        out = ["position,u,feature,x,y,z"]
        out += [f"{p},{uu:.10g},{n},{x:.10g},{y:.10g},{z:.10g}" for p, uu, n, (x, y, z) in zip(pos, u, names, pts)]
    else:
        mj = surface.motion.q.shape[1]
        out = ["i,j,feature,x,y,z"]
        out += [f"{p // mj},{p % mj},{n},{x:.10g},{y:.10g},{z:.10g}" for p, n, (x, y, z) in zip(pos, names, pts)]
    return "\n".join(out) + "\n"


def write_mesh(path: str, mesh: TriangleMesh, comment: str = "") -> None:
    """Write ``mesh`` as PLY, STL or OBJ chosen by the file extension (``-`` is refused: binary or large)."""
    low = str(path).lower()
    if low.endswith(".ply"):
        data, mode = ply_bytes(mesh, comment), "wb"
    elif low.endswith(".stl"):
        data, mode = stl_bytes(mesh), "wb"
    elif low.endswith(".obj"):
        data, mode = obj_text(mesh, comment), "w"
    else:
        raise OutputError(f"{path}: unknown mesh format; expected a .ply, .stl or .obj file name")
    with atomic_output(path, mode) as f:
        f.write(data)


def write_points(path: str, surface) -> None:
    with atomic_output(path, "w") as f:
        f.write(points_csv(surface))


def plot_png(path: str, mesh: TriangleMesh, title: str = "", key_points: np.ndarray | None = None,
             elev: float = 25.0, azim: float = -60.0, max_faces: int = 60000) -> None:
    """A shaded 3-D view of ``mesh`` coloured by feature, written as PNG (needs matplotlib)."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        from mpl_toolkits.mplot3d.art3d import Poly3DCollection
    except ImportError as exc:
        raise OutputError("--plot needs matplotlib (pip install 'cncmotion[plot]' or pip install matplotlib)") from exc
    faces = mesh.faces
    codes = mesh.face_feature
    if faces.shape[0] > max_faces:
        step = int(np.ceil(faces.shape[0] / max_faces))
        faces, codes = faces[::step], codes[::step]
    tri = mesh.vertices[faces]
    nrm = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    ln = np.linalg.norm(nrm, axis=1, keepdims=True)
    nrm = nrm / np.where(ln > 0, ln, 1.0)
    light = np.array([0.4, -0.5, 0.77])
    shade = 0.45 + 0.55 * np.abs(nrm @ (light / np.linalg.norm(light)))
    colours = _rgb(codes) / 255.0 * shade[:, None]
    fig = plt.figure(figsize=(9, 7), dpi=110)
    ax = fig.add_subplot(projection="3d")
    ax.add_collection3d(Poly3DCollection(tri, facecolors=colours, edgecolors=colours, linewidths=0.2,
                                         antialiased=False))
    lo, hi = mesh.vertices.min(axis=0), mesh.vertices.max(axis=0)
    if key_points is not None and len(key_points):
        kp = np.asarray(key_points, dtype=float)
        if kp.ndim == 3:  # a grid of key poses: its rows and columns
            for row in kp:
                ax.plot(*row.T, "k.-", ms=4, lw=0.6)
            for col in np.swapaxes(kp, 0, 1):
                ax.plot(*col.T, "k-", lw=0.6)
        else:
            ax.plot(*kp.T, "k.-", ms=5, lw=0.8)
        flat = kp.reshape(-1, 3)
        lo, hi = np.minimum(lo, flat.min(axis=0)), np.maximum(hi, flat.max(axis=0))
    # true proportions in a box fitted to the data (thin directions widened to 1/8 of the longest)
    span = np.maximum(hi - lo, max(np.max(hi - lo), 1e-9) / 8)
    mid = (lo + hi) / 2
    ax.set_xlim(mid[0] - span[0] / 2, mid[0] + span[0] / 2)
    ax.set_ylim(mid[1] - span[1] / 2, mid[1] + span[1] / 2)
    ax.set_zlim(mid[2] - span[2] / 2, mid[2] + span[2] / 2)
    ax.set_box_aspect(tuple(span / span.max()))
    ax.view_init(elev=elev, azim=azim)
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.set_zlabel("z")
    from matplotlib.patches import Patch

    present = sorted(set(int(c) for c in np.unique(mesh.face_feature)))
    handles = [Patch(color=np.array(FEATURE_RGB[FEATURES[c]]) / 255.0, label=FEATURES[c]) for c in present]
    ax.legend(handles=handles, loc="upper left", fontsize=8)
    if title:
        ax.set_title(title, fontsize=9)
    fig.tight_layout()
    import io

    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    plt.close(fig)
    with atomic_output(path, "wb") as f:
        f.write(buf.getvalue())
