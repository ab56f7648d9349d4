"""`SphereChecker`: a fast, conservative collision check on the sphere model, batched over configurations.

Every collision shape of the arm is covered by spheres (:mod:`.geometry`), so when the spheres
of two checked shapes are apart, the shapes are apart, and when a shape's spheres are clear of an
obstacle, the shape is: the check never calls a configuration free that the exact (coal) check
finds in collision. Obstacles are tested exactly (half spaces, boxes, cylinders, spheres) or by a
box that contains them (a mesh's hull).

The kernel computes the joint frames of each configuration from the Pinocchio model (revolute
and prismatic joints about any axis), then tests, pair by pair, one bounding sphere per shape
first and the shape's spheres only when those overlap (in the spirit of VAMP's vectorised
checks). ``backend="numba"`` compiles it (no Python per configuration); ``"numpy"`` vectorises
it over configurations with plain numpy; ``"auto"`` takes numba when it is installed.

``inflate`` (m) grows every sphere: a configuration is then free only with that much clearance.
:meth:`SphereChecker.motion_free` uses it to check a straight joint-space edge without
tunnelling: no point of the arm moves more than :meth:`swept` between two samples, the samples
are at most ``2 * inflate`` of swept distance apart, so every point of the arm between two
samples is within ``inflate`` of where it is at one of them.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
import pinocchio as pin

from .._numba import ENABLED as HAVE_NUMBA
from ._loci import scene_pair_bounds
from .errors import CollisionInputError

Backend = Literal["auto", "numba", "numpy"]

PLANE, BOX, CYLINDER, SPHERE = 0, 1, 2, 3
_KERNELS: dict[str, object] = {}
#: Largest step (m of the fastest shape's motion) an edge check takes from one sample: beyond it the
#: pair tests stop early (a smaller cap makes samples cheaper and more of them; 0.1 m took the
#: fewest microseconds per plan in the cluttered scene of ``benchmarks/bench_collision.py``).
EDGE_CAP = 0.1


def _kernels():  # pragma: no cover - compiled
    if not _KERNELS:
        from . import _sphere_kernel

        _KERNELS["many"] = _sphere_kernel.many
        _KERNELS["few"] = _sphere_kernel.few
        _KERNELS["edge_rates"] = _sphere_kernel.edge_rates
        _KERNELS["pack"] = _sphere_kernel.pack
    return _KERNELS


_ORDERS: dict[int, np.ndarray] = {}
#: Up to this many configurations per call go to the packed kernel entry (cheaper to call).
_FEW = 64
#: The numpy backend checks configurations in blocks of at most this many sphere pairs in all.
_NUMPY_PAIRS_PER_BLOCK = 2_000_000


def _coarse_to_fine(k: int) -> np.ndarray:
    """The k + 1 parameters i / k (i = 0..k) in coarse-to-fine order: both ends, the middle, the
    middles of the halves, ... (breadth first), so that a blocked edge is found after few samples."""
    out = _ORDERS.get(k)
    if out is None:
        order, queue, head = [0, k], [(0, k)], 0
        while head < len(queue):
            lo, hi = queue[head]
            head += 1
            if hi - lo > 1:
                mid = (lo + hi) // 2
                order.append(mid)
                queue += [(lo, mid), (mid, hi)]
        out = _ORDERS[k] = np.array(order[: k + 1] if k > 0 else [0], dtype=float) / max(k, 1)
    return out


def _joint_table(model: pin.Model) -> tuple[np.ndarray, ...]:
    """The chain as the kernels read it: parent, kind, q index, placement (Rp, tp) and axis per joint.

    ``kind[j]`` is ``(type, frame axis, identity placement)``: type 0 fixed (the root), 1 revolute,
    2 prismatic; the index 0, 1, 2 of the frame axis a revolute joint turns about, or -1 for any
    other axis; 1 when the placement does not rotate (the kernels then skip that product).
    """
    J = model.njoints
    parent = np.array([model.parents[j] for j in range(J)], dtype=np.int64)
    kind = np.zeros((J, 3), dtype=np.int64)
    kind[:, 1] = -1
    qi = np.zeros(J, dtype=np.int64)
    ax = np.zeros((J, 3))
    Rp = np.zeros((J, 3, 3))
    tp = np.zeros((J, 3))
    Rp[0] = np.eye(3)
    for j in range(1, J):
        jm = model.joints[j]
        name = jm.shortname()
        M = model.jointPlacements[j]
        Rp[j], tp[j] = M.rotation, M.translation
        kind[j, 2] = int(np.array_equal(Rp[j], np.eye(3)))
        qi[j] = jm.idx_q
        if name in ("JointModelRX", "JointModelRY", "JointModelRZ"):
            kind[j, 0], kind[j, 1] = 1, "XYZ".index(name[-1])
            ax[j, kind[j, 1]] = 1.0
        elif name == "JointModelRevoluteUnaligned":
            kind[j, 0], ax[j] = 1, np.asarray(jm.extract().axis, dtype=float)
        elif name in ("JointModelPX", "JointModelPY", "JointModelPZ"):
            kind[j, 0] = 2
            ax[j, "XYZ".index(name[-1])] = 1.0
        elif name == "JointModelPrismaticUnaligned":
            kind[j, 0], ax[j] = 2, np.asarray(jm.extract().axis, dtype=float)
        else:
            raise CollisionInputError("arm", f"the sphere checker handles revolute and prismatic joints, not {name}")
    return parent, kind, qi, Rp, tp, ax


class SphereChecker:
    """The conservative sphere check of an arm in a scene (built by :class:`CollisionChecker`).

    Args:
        arm: The arm (its Pinocchio model).
        groups: For each checked arm shape: ``(joint index, centres (k, 3), radii (k,))`` in the
            joint frame (m).
        self_pairs: ``(a, b)`` indices into ``groups`` of the self pairs to check.
        obstacles: ``(kind, pose 4x4, params)`` with kind ``PLANE`` (params n, d), ``BOX``
            (half sizes), ``CYLINDER`` (radius, half length), ``SPHERE`` (radius).
        scene_pairs: ``(group, obstacle)`` pairs to check.
        inflate: Clearance (m) by which every sphere is grown.
        backend: ``"auto"``, ``"numba"`` or ``"numpy"``.
    """

    def __init__(
        self, arm, groups, self_pairs, obstacles, scene_pairs, inflate: float = 0.0, backend: Backend = "auto"
    ):
        if backend == "auto":
            backend = "numba" if HAVE_NUMBA else "numpy"
        if backend not in ("numba", "numpy"):
            raise CollisionInputError("backend", f"expected 'auto', 'numba' or 'numpy', got {backend!r}")
        if backend == "numba" and not HAVE_NUMBA:
            raise CollisionInputError("backend", "'numba' needs the numba package (pip install arm5-pin[fast])")
        self.backend = backend
        self.arm = arm
        self.nq = arm.model.nq
        self.inflate = float(inflate)
        self._joints = _joint_table(arm.model)
        gj, gs, ge, bc, br, sc, sr = [], [], [], [], [], [], []
        start = 0
        for j, c, r in groups:
            c, r = np.asarray(c, float).reshape(-1, 3), np.asarray(r, float)
            centre = (c.min(axis=0) + c.max(axis=0)) / 2.0
            gj.append(j)
            gs.append(start)
            ge.append(start + len(r))
            start += len(r)
            bc.append(centre)
            br.append(float(np.max(np.linalg.norm(c - centre, axis=1) + r)))
            sc.append(c)
            sr.append(r)
        self._groups = (
            np.array(gj, dtype=np.int64),
            np.array(gs, dtype=np.int64),
            np.array(ge, dtype=np.int64),
            np.array(bc, dtype=float).reshape(-1, 3),
            np.array(br, dtype=float),
            np.concatenate(sc) if sc else np.zeros((0, 3)),
            np.concatenate(sr) if sr else np.zeros(0),
        )
        sp = np.array(self_pairs, dtype=np.int64).reshape(-1, 2)
        gp = np.array(scene_pairs, dtype=np.int64).reshape(-1, 2)
        # shapes farther down the chain first (a joint's index is above its parent's): they sweep
        # more space and collide more often, so a blocked configuration is found after fewer pairs
        gjs = np.array([j for j, _, _ in groups], dtype=np.int64)
        if len(gp):
            gp = gp[np.lexsort((gp[:, 1], gp[:, 0], -gjs[gp[:, 0]]))]
        O = len(obstacles)
        ot = np.zeros(O, dtype=np.int64)
        oR = np.zeros((O, 3, 3))
        otr = np.zeros((O, 3))
        op = np.zeros((O, 4))
        for k, (kind, T, params) in enumerate(obstacles):
            ot[k], oR[k], otr[k] = kind, np.asarray(T)[:3, :3], np.asarray(T)[:3, 3]
            op[k, : len(params)] = params
        # radius of a sphere about each obstacle's centre that contains it (planes: unused)
        obr = np.where(
            ot == BOX,
            np.linalg.norm(op[:, :3], axis=1),
            np.where(ot == CYLINDER, np.hypot(op[:, 0], op[:, 1]), op[:, 0]),
        )
        self._pairs = (np.ascontiguousarray(sp[:, 0]), np.ascontiguousarray(sp[:, 1]))
        self._scene = (np.ascontiguousarray(gp[:, 0]), np.ascontiguousarray(gp[:, 1]), ot, oR, otr, op)
        self._obr = np.ascontiguousarray(obr)
        self.n_spheres = int(len(self._groups[6]))
        size = self._groups[2] - self._groups[1]
        self._sphere_pairs = int(np.sum(size[sp[:, 0]] * size[sp[:, 1]]) + np.sum(size[gp[:, 0]]))
        self._reach = self._joint_reach()
        self._pair_reach = self._relative_reach()
        # how close each scene pair's shape can ever come to its obstacle: pairs that cannot come
        # within the distance a check looks at are left out of it (_scene_pairs)
        gj_, bc_, br_ = self._groups[0], self._groups[3], self._groups[4]
        pg_, po_ = self._scene[0], self._scene[1]
        self._scene_bound = scene_pair_bounds(self._joints, gj_, bc_, br_, pg_, po_, ot, otr, op, self._obr)
        self._active: dict[float, tuple[np.ndarray, np.ndarray]] = {}
        self._packs: dict[float, tuple[np.ndarray, np.ndarray]] = {}
        self._out1 = np.zeros(1, dtype=np.bool_)
        self._counts = np.zeros(1, dtype=np.int64)

    # -- sizes ---------------------------------------------------------------------------
    def _joint_reach(self) -> np.ndarray:
        """R_j (m, per rad or per m): no point of the arm moves more than sum_j R_j |dq_j|.

        Also sets ``_group_reach`` ``(G, nq)``: the same per shape (no point of shape g moves more
        than sum_j R_gj |dq_j|; zero for the joints that do not move it)."""
        parent, kind, qi, Rp, tp, ax = self._joints
        gj, gs, ge, _, _, sc, sr = self._groups
        reach = np.zeros(self.nq)
        self._group_reach = np.zeros((len(gj), self.nq))
        for g in range(len(gj)):
            far = float(np.max(np.linalg.norm(sc[gs[g] : ge[g]], axis=1) + sr[gs[g] : ge[g]])) if ge[g] > gs[g] else 0
            j = int(gj[g])
            c, r = sc[gs[g] : ge[g]], sr[gs[g] : ge[g]]
            perp = c - np.outer(c @ ax[j], ax[j])
            path, off_axis = far, float(np.max(np.linalg.norm(perp, axis=1) + r)) if len(r) else 0.0
            while j > 0:  # walk up: joint j moves everything below it by (distance from its axis) x angle
                if kind[j, 0] == 1:
                    reach[qi[j]] = max(reach[qi[j]], off_axis)
                    self._group_reach[g, qi[j]] = max(self._group_reach[g, qi[j]], off_axis)
                elif kind[j, 0] == 2:
                    reach[qi[j]] = max(reach[qi[j]], 1.0)
                    self._group_reach[g, qi[j]] = 1.0
                p = int(parent[j])
                along = float(ax[p] @ tp[j]) if p > 0 else 0.0
                off_axis = path + float(np.linalg.norm(tp[j] - along * ax[p]))  # from the parent's axis
                path += float(np.linalg.norm(tp[j]))  # from the parent's origin
                j = p
        return reach

    def _relative_reach(self) -> np.ndarray:
        """``(P, nq)``: per self pair and joint, a bound (m per rad, or per m) on how fast the pair's
        two shapes move relative to each other through that joint.

        A joint above both shapes moves them together (it does not change their distance); only the
        joints on one shape's chain and not on the other's count, each with the bound of the shape
        it moves (:attr:`_group_reach`), since in the frame of the lowest joint they share each
        shape moves only by the joints between that joint and its own.
        """
        parent = self._joints[0]
        gj = self._groups[0]

        def chain(j: int) -> set[int]:
            out = set()
            while j > 0:
                out.add(j)
                j = int(parent[j])
            return out

        qi = self._joints[2]
        pa, pb = self._pairs
        out = np.zeros((len(pa), self.nq))
        for k, (g1, g2) in enumerate(zip(pa, pb, strict=True)):
            c1, c2 = chain(int(gj[g1])), chain(int(gj[g2]))
            for j in c1 - c2:
                out[k, qi[j]] = self._group_reach[g1, qi[j]]
            for j in c2 - c1:
                out[k, qi[j]] = self._group_reach[g2, qi[j]]
        return out

    @property
    def reach(self) -> np.ndarray:
        """Per joint, the farthest any sphere surface is from it along the chain (m): see :meth:`swept`."""
        return self._reach.copy()

    def swept(self, q_a: np.ndarray, q_b: np.ndarray) -> np.ndarray:
        """Upper bound (m) on how far any point of the arm moves on the straight joint-space move a -> b."""
        return np.abs(np.asarray(q_b) - np.asarray(q_a)) @ self._reach

    # -- checks --------------------------------------------------------------------------
    def _scene_pairs(self, reach: float) -> tuple[np.ndarray, np.ndarray]:
        """The scene pairs ``(groups, obstacles)`` a check needs whose pair tests look no farther
        than ``reach`` (m): the others can never come that close (:mod:`._loci`), in any configuration."""
        out = self._active.get(reach)
        if out is None:
            keep = self._scene_bound < reach
            pg, po = self._scene[0], self._scene[1]
            out = self._active[reach] = (np.ascontiguousarray(pg[keep]), np.ascontiguousarray(po[keep]))
        return out

    def _arrays(self, reach: float) -> tuple[np.ndarray, ...]:
        """The model's arrays for the kernels, with the scene pairs for ``reach``."""
        parent, kind, qi, Rp, tp, ax = self._joints
        return (
            parent,
            kind,
            qi,
            Rp,
            tp,
            ax,
            *self._groups,
            *self._pairs,
            *self._scene_pairs(reach),
            *self._scene[2:],
            self._obr,
        )

    def _packed(self, reach: float) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`_arrays` packed into one float and one int array for the compiled kernels (made once per reach)."""
        out = self._packs.get(reach)
        if out is None:
            out = self._packs[reach] = _kernels()["pack"](*self._arrays(reach))
        return out

    def in_collision(self, q: object, inflate: float | None = None) -> bool | np.ndarray:
        """Whether the sphere model collides at ``q`` ``(n,)`` -> bool, ``(..., n)`` -> bool array."""
        Q = np.asarray(q, dtype=np.float64)
        if Q.ndim == 0 or Q.shape[-1] != self.nq:
            raise CollisionInputError("q", f"expected shape (..., {self.nq}), got {Q.shape}")
        flat = np.ascontiguousarray(Q.reshape(-1, self.nq))
        out = self._run(flat, self.inflate if inflate is None else inflate, first=False)[0]
        return bool(out[0]) if Q.ndim == 1 else out.reshape(Q.shape[:-1])

    def state_free(self, q: np.ndarray, inflate: float | None = None) -> bool:
        """Fast path for one configuration ``(n,)`` float64 (no input checks): spheres free."""
        infl = self.inflate if inflate is None else inflate
        if self.backend != "numba":
            return not self._numpy(q.reshape(1, -1), infl)[0]
        fb, ib = self._packed(infl)
        return _kernels()["few"](q.reshape(1, -1), self._out1, True, fb, ib, float(infl)) < 0

    def first_collision(self, Q: np.ndarray, inflate: float | None = None) -> int:
        """Index of the first row of ``Q`` ``(k, n)`` whose spheres collide, or -1 (stops there)."""
        flat = np.ascontiguousarray(np.asarray(Q, dtype=np.float64).reshape(-1, self.nq))
        return self._run(flat, self.inflate if inflate is None else inflate, first=True)[1]

    def _run(self, flat: np.ndarray, inflate: float, first: bool) -> tuple[np.ndarray, int]:
        if self.backend == "numba":
            out = np.zeros(len(flat), dtype=np.bool_)
            if len(flat) <= _FEW:
                k = _kernels()["few"](flat, out, first, *self._packed(inflate), float(inflate))
            else:
                k = _kernels()["many"](flat, out, first, *self._arrays(inflate), float(inflate))
            return out, int(k)
        out = np.zeros(len(flat), dtype=bool)
        # configurations per block: at most about 2 million sphere pairs (some 50 MB per temporary)
        step = max(1, min(2048, _NUMPY_PAIRS_PER_BLOCK // max(1, self._sphere_pairs)))
        for s in range(0, len(flat), step):
            out[s : s + step] = self._numpy(flat[s : s + step], inflate)
            if first and out[s : s + step].any():
                return out, s + int(np.argmax(out[s : s + step]))
        return out, (int(np.argmax(out)) if (first and out.any()) else -1)

    def motion_free(self, q_a: np.ndarray, q_b: np.ndarray, inflate: float | None = None) -> bool:
        """Whether the straight joint-space move a -> b is free of collision for the spheres.

        Samples the edge so that no point moves more than ``2 * inflate`` between samples and
        checks them, grown by ``inflate``, in one call that stops at the first collision.
        """
        infl = self.inflate if inflate is None else inflate
        if infl <= 0:
            raise CollisionInputError("inflate", f"a motion check needs inflate > 0 m, got {infl}")
        q_a = np.asarray(q_a, dtype=np.float64)
        d = np.asarray(q_b, dtype=np.float64) - q_a
        k = max(1, math.ceil(float(np.abs(d) @ self._reach) / (2.0 * infl)))
        Q = q_a + _coarse_to_fine(k)[:, None] * d  # midpoints first: a blocked edge is found early
        return self.first_collision(Q, infl) < 0

    def edge_free(self, q_a: np.ndarray, q_b: np.ndarray, inflate: float | None = None) -> tuple[bool, int]:
        """:meth:`motion_free` by conservative advancement on the sphere model (numba backend).

        Each sample's clearance (a lower bound from the spheres, bounding spheres first), pair by
        pair divided by how fast that pair's shapes can move on the edge (a shape against an
        object: its own bound from the joints that move it; two shapes of the arm: their bound
        relative to each other, from the joints between them), sets the step to the next: at least
        the ``2 * inflate`` of
        swept distance of :meth:`motion_free`, longer where the arm is clear or the shapes near
        something move slowly, from both ends until the covered parts meet. The same
        guarantee: between samples no sphere comes closer than 0, at the samples not closer than
        ``inflate``. Returns ``(free, samples checked)``; ``q_a``, ``q_b`` are float64 ``(n,)``.
        """
        infl = self.inflate if inflate is None else inflate
        if infl <= 0:
            raise CollisionInputError("inflate", f"a motion check needs inflate > 0 m, got {infl}")
        if self.backend != "numba":
            q_b = np.asarray(q_b, dtype=np.float64)
            k = max(1, math.ceil(float(self.swept(q_a, q_b)) / (2.0 * infl)))
            return self.motion_free(q_a, q_b, infl), k + 1
        # the pair tests of an edge look as far as the inflation or the step cap (see edge_rates)
        fb, ib = self._packed(max(infl, EDGE_CAP))
        counts = self._counts
        before = counts[0]
        reach, preach = self._group_reach, self._pair_reach
        free = _kernels()["edge_rates"](q_a, q_b, reach, preach, fb, ib, float(infl), EDGE_CAP, counts)
        return bool(free), int(counts[0] - before)

    # -- numpy backend -------------------------------------------------------------------
    def _frames(self, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        parent, kind, qi, Rp, tp, ax = self._joints
        N, J = len(Q), len(parent)
        R = np.empty((N, J, 3, 3))
        t = np.empty((N, J, 3))
        R[:, 0], t[:, 0] = np.eye(3), 0.0
        for j in range(1, J):
            p = parent[j]
            Rm = R[:, p] @ Rp[j]
            tm = R[:, p] @ tp[j] + t[:, p]
            if kind[j, 0] == 1:
                th = Q[:, qi[j]]
                c, s = np.cos(th), np.sin(th)
                u = ax[j]
                K = np.array([[0, -u[2], u[1]], [u[2], 0, -u[0]], [-u[1], u[0], 0]])
                Rot = c[:, None, None] * np.eye(3) + s[:, None, None] * K + (1 - c)[:, None, None] * np.outer(u, u)
                Rm = Rm @ Rot
            elif kind[j, 0] == 2:
                tm = tm + Q[:, qi[j], None] * (Rm @ ax[j])
            R[:, j], t[:, j] = Rm, tm
        return R, t

    def _numpy(self, Q: np.ndarray, infl: float) -> np.ndarray:
        gj, gs, ge, _, _, sc, sr = self._groups
        R, t = self._frames(Q)
        sj = np.repeat(gj, ge - gs)
        C = np.einsum("nsab,sb->nsa", R[:, sj], sc) + t[:, sj]  # (N, S, 3) sphere centres
        hit = np.zeros(len(Q), dtype=bool)
        pg, po, ot, oR, otr, op = self._scene
        for o in range(len(ot)):
            groups = pg[po == o]
            if len(groups) == 0:
                continue
            idx = np.concatenate([np.arange(gs[g], ge[g]) for g in groups])
            P = C[:, idx]
            if ot[o] == PLANE:
                d = P @ op[o, :3] - op[o, 3]
            elif ot[o] == SPHERE:
                d = np.linalg.norm(P - otr[o], axis=-1) - op[o, 0]
            else:
                L = (P - otr[o]) @ oR[o]
                if ot[o] == BOX:
                    qv = np.abs(L) - op[o, :3]
                else:
                    qv = np.stack([np.hypot(L[..., 0], L[..., 1]) - op[o, 0], np.abs(L[..., 2]) - op[o, 1]], axis=-1)
                d = np.linalg.norm(np.maximum(qv, 0.0), axis=-1) + np.minimum(qv.max(axis=-1), 0.0)
            hit |= np.any(d < sr[idx] + infl, axis=-1)
        pa, pb = self._pairs
        if len(pa):
            ia = np.concatenate(
                [np.repeat(np.arange(gs[a], ge[a]), ge[b] - gs[b]) for a, b in zip(pa, pb, strict=True)]
            )
            ib = np.concatenate([np.tile(np.arange(gs[b], ge[b]), ge[a] - gs[a]) for a, b in zip(pa, pb, strict=True)])
            d2 = np.sum((C[:, ia] - C[:, ib]) ** 2, axis=-1)
            hit |= np.any(d2 < (sr[ia] + sr[ib] + 2 * infl) ** 2, axis=-1)
        return hit
