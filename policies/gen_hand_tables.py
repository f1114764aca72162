"""Regenerate the tables in ``policies/hand.py`` from the dm_control Jaco model (a development tool).

    .venv/bin/python -m policies.gen_hand_tables [VOXEL_M] > /tmp/tables.py

Prints ``PALM``, ``FINGERS``, ``FINGER_ANCHORS``, ``FINGER_AXES``, ``WRIST_AXIS`` and ``WRIST_RINGS``: support
points of the hand's collision hulls in the pinch-site frame with the fingers open, for pasting into
``policies/hand.py``. Needs MuJoCo and SciPy (both come with dm_control).
"""

# ruff: noqa
import sys


def main() -> None:
    """Measure the hand and print the tables."""
    import logging
    import mujoco
    import numpy as np

    logging.disable(logging.WARNING)
    from envs import make_env

    env = make_env("lift_brick")
    env.reset(0)
    ph = env.physics
    m = ph.model.ptr
    d = mujoco.MjData(m)
    r = env.robot_model()
    Q0 = 0.15
    d.qpos[:] = ph.data.qpos
    d.qpos[r.finger_qpos] = Q0
    mujoco.mj_forward(m, d)
    R = d.site_xmat[r.pinch_site].reshape(3, 3).copy()
    p = d.site_xpos[r.pinch_site].copy()

    def dirs(n):
        k = np.arange(n) + 0.5
        phi = np.arccos(1 - 2 * k / n)
        th = np.pi * (1 + 5**0.5) * k
        return np.c_[np.cos(th) * np.sin(phi), np.sin(th) * np.sin(phi), np.cos(phi)]

    from scipy.spatial import ConvexHull

    VOXEL = float(sys.argv[1]) if len(sys.argv) > 1 else 0.008

    def support_dirs(pts, n):
        return pts[np.unique(np.argmax(pts @ dirs(n).T, axis=0))]

    def surface(pts, n):
        """hull surface samples, voxel-downsampled (hull vertices kept first)"""
        hull = ConvexHull(pts)
        samples = [support_dirs(pts, n)]
        for tri in hull.simplices:
            a, b, c = pts[tri]
            size = max(np.linalg.norm(b - a), np.linalg.norm(c - a), np.linalg.norm(c - b))
            k = int(np.ceil(size / (VOXEL / 2)))
            for i in range(k + 1):
                for j in range(k + 1 - i):
                    samples.append((a + (b - a) * i / k + (c - a) * j / k)[None])
        allp = np.vstack(samples)
        keys = np.floor(allp / VOXEL).astype(int)
        _, idx = np.unique(keys, axis=0, return_index=True)
        # vertices first: prefer them within their voxel
        nv = len(samples[0])
        vkeys = {tuple(k) for k in keys[:nv]}
        keep = [i for i in idx if i >= nv and tuple(keys[i]) not in vkeys]
        return allp[sorted(set(keep) | set(range(nv)))]

    def hull_pts(g):
        if m.geom_type[g] == 7:
            mid = m.geom_dataid[g]
            v = m.mesh_vert[m.mesh_vertadr[mid] : m.mesh_vertadr[mid] + m.mesh_vertnum[mid]]
        elif m.geom_type[g] == 5:
            rad, h = m.geom_size[g][:2]
            a = np.linspace(0, 2 * np.pi, 16, endpoint=False)
            v = np.vstack([np.c_[rad * np.cos(a), rad * np.sin(a), np.full(16, z)] for z in (-h, h)])
        w = v @ d.geom_xmat[g].reshape(3, 3).T + d.geom_xpos[g]
        return (w - p) @ R

    bname = lambda g: mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, m.geom_bodyid[g]) or ""
    palm, fingers, wrist = [], {0: [], 1: [], 2: []}, []
    for g in range(m.ngeom):
        b = bname(g)
        if not m.geom_contype[g]:
            continue
        if "b_finger" in b:
            fingers[int(b[-1]) - 1].append(support_dirs(hull_pts(g), 40))
        elif "jaco_hand" in b or b.endswith("b_6"):
            gname = mujoco.mj_id2name(m, 5, g)
            palm.append(surface(hull_pts(g), 96 if "main" in gname else 24))
        elif b.endswith("b_5"):
            wrist.append(hull_pts(g))
    palm = np.vstack(palm)
    fingers = [np.vstack(fingers[k]) for k in range(3)]
    wrist = np.vstack(wrist)
    j6 = [j for j in range(m.njnt) if (mujoco.mj_id2name(m, 3, j) or "").endswith("joint_6")][0]
    c6 = ((d.xanchor[j6] - p) @ R)[:2]
    # wrist link as rings about joint 6 (bands of 3 cm)
    zs = wrist[:, 2]
    rad = np.hypot(wrist[:, 0] - c6[0], wrist[:, 1] - c6[1])
    rings = []
    edges = np.linspace(zs.min(), zs.max(), 4)
    for lo, hi in zip(edges[:-1], edges[1:]):
        sel = (zs >= lo - 1e-9) & (zs <= hi + 1e-9)
        rings.append((round(float(lo), 3), round(float(hi), 3), round(float(rad[sel].max()), 3)))
    anchors, axes = [], []
    for k in range(3):
        b = [bb for bb in range(m.nbody) if (mujoco.mj_id2name(m, 1, bb) or "").endswith(f"b_finger_{k + 1}")][0]
        jid = m.body_jntadr[b]
        anchors.append((d.xanchor[jid] - p) @ R)
        axes.append(d.xaxis[jid] @ R)

    def arr(a, ind="    "):
        a = np.unique(np.round(np.asarray(a), 3), axis=0) if len(a) > 3 else np.asarray(a)
        rows = [f"({', '.join(f'{v:.3f}' for v in row)})" for row in a]
        lines, cur = [], ind
        for rr in rows:
            if len(cur) + len(rr) + 2 > 118:
                lines.append(cur.rstrip())
                cur = ind
            cur += rr + ", "
        lines.append(cur.rstrip())
        return "\n".join(lines)

    print(f"PALM = np.array([\n{arr(palm)}\n])")
    print("FINGERS = (")
    for f in fingers:
        print(f"    np.array([\n{arr(f, '        ')}\n    ]),")
    print(")")
    print(f"FINGER_ANCHORS = np.array([\n{arr(anchors)}\n])")
    print(f"FINGER_AXES = np.array([\n{arr(axes)}\n])")
    print(f"WRIST_AXIS = ({c6[0]:.4f}, {c6[1]:.4f})")
    print(f"WRIST_RINGS = {tuple(rings)}")
    print("#", palm.shape, [f.shape for f in fingers], file=sys.stderr)


if __name__ == "__main__":
    main()
