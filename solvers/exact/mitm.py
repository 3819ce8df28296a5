"""The meet-in-the-middle step of ``bnb`` (:mod:`solvers.exact.bnb`'s module docstring).

A node of four or more cameras whose two halves have few enough candidate
combinations is solved by tabulating each half's combinations within the budget and
pairing them off, best bound first, until no bound beats the incumbent.
:class:`MeetInTheMiddle` holds the step; the search class of :mod:`solvers.exact.bnb`
inherits it and provides the attributes it reads (costs, masks, weights, the
incumbent, the deadline and the tie tolerance).
"""

from __future__ import annotations

import numpy as np

__all__ = ["MeetInTheMiddle", "MITM_ELEMS"]

#: Largest table of sums (combinations x points) one half may hold.
MITM_ELEMS = 4_000_000


class _Choices:
    """The candidates of a half's combinations, decoded when asked for (only the
    incumbents need them): ``choices[t]`` is the candidate of each camera of the half
    in combination ``t``."""

    def __init__(self, cands, codes):
        self.cands, self.codes = cands, codes

    def leading_digits(self, t):
        """The positions, among their live candidates, of the first and the second
        camera's candidates in each combination ``t`` (zeros for a second camera the
        half does not have)."""
        rest = 1
        for c in self.cands[1:]:
            rest *= c.size
        first, low = np.divmod(self.codes[t], rest)
        if len(self.cands) < 2:
            return first, np.zeros_like(first)
        return first, low // (rest // self.cands[1].size)

    def __getitem__(self, t) -> np.ndarray:
        code = int(self.codes[t])
        out = np.empty(len(self.cands), dtype=np.int64)
        for r in range(len(self.cands) - 1, -1, -1):
            code, d = divmod(code, self.cands[r].size)
            out[r] = self.cands[r][d]
        return out


class MeetInTheMiddle:
    """The meet-in-the-middle methods of ``bnb``'s search (a mixin)."""

    @staticmethod
    def _split(n_ok):
        """Positions ``0..R-1`` (``R >= 2``) in two non-empty halves whose candidate
        counts multiply to about the same (largest first, each to the half with the
        smaller product, then the fewer cameras)."""
        halves, prods = ([], []), [1, 1]
        for r in np.argsort(-n_ok, kind="stable"):
            h = 0 if (prods[0], len(halves[0])) <= (prods[1], len(halves[1])) else 1
            halves[h].append(int(r))
            prods[h] *= int(n_ok[r])
        return halves, prods

    def _combos(self, pos, A, ok, cost, limit, base):
        """Every choice of candidates for the cameras at ``pos`` whose cost keeps
        within ``limit``: their sums ``base + A`` (n, P), costs (n,) and a decoder
        of the candidates (:class:`_Choices`), cheapest first."""
        cands = [np.flatnonzero(ok[r]) for r in pos]
        cmin = [float(cost[r, c].min()) for r, c in zip(pos, cands)]
        n_p = A.shape[2]
        last = len(pos) - 1
        # code: the choice in mixed radix over the cameras' live candidates
        S, c, code = None, np.zeros(1), np.zeros(1, dtype=np.int64)
        for t, (r, cand) in enumerate(zip(pos, cands)):
            a = A[r] if cand.size == A.shape[1] else A[r, cand]
            c = (c[:, None] + cost[r, cand][None, :]).ravel()
            code = (code[:, None] * cand.size + np.arange(cand.size)).ravel()
            keep = c <= limit - sum(cmin[t + 1:])
            n_keep = np.count_nonzero(keep)
            if t == last:
                sel = np.flatnonzero(keep)
                sel = sel[np.argsort(c[sel], kind="stable")]
                choices = _Choices(cands, code[sel])
                if S is None:
                    return base + a[sel], c[sel], choices
                # the two parts of each survivor, added in chunks into the result (no
                # large temporary)
                q, k = np.divmod(sel, cand.size)
                out = np.empty((sel.size, n_p))
                step = max(1, self.chunk_elems // max(1, n_p))
                for u in range(0, sel.size, step):
                    np.add(S[q[u:u + step]], a[k[u:u + step]], out=out[u:u + step])
                return out, c[sel], choices
            # the sums grow by broadcasting (no gathers); the combinations that
            # cannot keep the limit go when they are many, and at the end
            S = base + a if S is None else (S[:, None, :] + a[None, :, :]).reshape(-1, n_p)
            if n_keep < 0.7 * keep.size:
                S, c, code = S[keep], c[keep], code[keep]

    def _rows_value(self, S1, i1, S2, i2, w):
        """Values of the row pairs ``(S1[i1[t]], S2[i2[t]])``: binary, the weight where
        ``S2 >= S1`` (``S1`` holds what is still needed); soft, the value of the sum.
        In chunks of rows, so that no temporary array is large (large ones cost a
        fresh mapping of memory each time)."""
        out = np.empty(len(i1))
        step = max(1, self.chunk_elems // max(1, S1.shape[1]))
        for t in range(0, len(i1), step):
            a, b = S1[i1[t:t + step]], S2[i2[t:t + step]]
            if self.binary:
                out[t:t + step] = (b >= a) @ w
            else:
                out[t:t + step] = np.minimum(1.0, 0.5 * (a + b)) @ w
        return out

    def _pair_values(self, TX, SX, xs, SY, w):
        """Values (len(xs), len(SY)) of every x of ``xs`` with every row of ``SY``
        (rows of sums, or point-wise bests of groups of them)."""
        if self.binary:
            return (SY[None, :, :] >= TX[xs][:, None, :]) @ w
        return np.minimum(1.0, 0.5 * (SX[xs][:, None, :] + SY[None, :, :])) @ w

    @staticmethod
    def _group_max(S, key):
        """Group the rows of ``S`` by ``key``: each row's group (0, 1, ... in the order
        of the keys) and each group's point-wise maximum."""
        order = np.argsort(key, kind="stable")
        ks = key[order]
        head = np.empty(ks.size, dtype=bool)
        head[0] = True
        np.not_equal(ks[1:], ks[:-1], out=head[1:])
        group = np.empty(ks.size, dtype=np.int64)
        group[order] = np.cumsum(head) - 1
        return group, np.maximum.reduceat(S[order], np.flatnonzero(head), axis=0)

    def _prefix_max(self, S, n):
        """``M[t] = S[:n[t]].max(axis=0)`` for the prefix lengths ``n >= 1`` (rows of
        ``M`` for the distinct lengths, and each length's row)."""
        if n.size > 1 and np.all(n[1:] <= n[:-1]):
            # the usual case (combinations cheapest first, so the prefix lengths fall):
            # the distinct lengths without a sort
            head = np.empty(n.size, dtype=bool)
            head[0] = True
            np.not_equal(n[1:], n[:-1], out=head[1:])
            lengths = n[head][::-1]
            row = (lengths.size - 1) - (np.cumsum(head) - 1)
        else:
            lengths, row = np.unique(n, return_inverse=True)
        starts = np.concatenate([[0], lengths[:-1]])
        M = np.maximum.reduceat(S[:lengths[-1]], starts, axis=0)
        np.maximum.accumulate(M, axis=0, out=M)
        return M, row

    def _mitm(self, rem, A, s, w, const, b_rem, local, ok, cost, halves):
        """Solve the node exactly by splitting its cameras into two halves ``X`` and
        ``Y``: every combination of each half is tabulated; each one's bound is its
        value with the other half at its point-wise best among the combinations the
        budget leaves to it; the combinations of ``X`` are then evaluated best bound
        first against the ``Y`` combinations whose own bound still beats the
        incumbent, until no bound does."""
        X, Y = halves
        cost_r = np.where(ok, cost, np.inf)
        cmin = cost_r.min(axis=1)
        thr = self.thr
        SX, CX, KX = self._combos(X, A, ok, cost, b_rem - float(cmin[Y].sum()), s)
        SY, CY, KY = self._combos(Y, A, ok, cost, b_rem - float(cmin[X].sum()), 0.0)
        if CX.size == 0 or CY.size == 0:
            return
        # pair (x, y) keeps the budget iff CY[y] <= D[x]; D falls as CX rises, so the
        # y that x may take and the x that y may take are both prefixes
        D = b_rem - CX
        # binary: a pair covers j iff SY[y, j] >= TX[x, j]
        TX = thr - SX if self.binary else SX
        xs = np.flatnonzero(np.searchsorted(CY, D, side="right") > 0)
        ys = np.flatnonzero(np.searchsorted(-D, -CY, side="right") > 0)
        ubx = np.full(CX.size, -np.inf)
        uby = np.full(CY.size, -np.inf)
        bar = self.best_obj + self.tie - const
        # a pair that beats the incumbent has both bounds above it, so each half's
        # bounds need only the other half's combinations still alive: a few rounds
        # shrink both sides
        for rnd in range(self.mitm_rounds):
            n_before = xs.size + ys.size
            if xs.size == 0 or ys.size == 0:
                break
            SYs = SY[ys]
            ny = np.searchsorted(CY[ys], D[xs], side="right")
            f = ny > 0
            xs, ny = xs[f], ny[f]
            if xs.size == 0:
                break
            M, row = self._prefix_max(SYs, ny)
            # (binary: the same comparison as the pairs below, so that no pair beats
            # its bound)
            ubx[xs] = self._rows_value(TX, xs, M, row, w)
            if rnd == 0 and self.root_bound is None:
                self.root_bound = const + float(ubx.max())
            xs = xs[ubx[xs] > bar]
            if xs.size == 0:
                break
            nx = np.searchsorted(-D[xs], -CY[ys], side="right")
            f = nx > 0
            ys, nx = ys[f], nx[f]
            if ys.size == 0:
                break
            M, row = self._prefix_max(SX[xs], nx)
            if self.binary:
                # SX <= M, so thr - M <= thr - SX: no pair beats this bound either
                M = thr - M
            uby[ys] = self._rows_value(M, row, SY, ys, w)
            ys = ys[uby[ys] > bar]
            if xs.size + ys.size > 0.8 * n_before:
                break
        if self.root_bound is None:
            self.root_bound = const + float(max(ubx.max(), uby.max()))
        xs = xs[np.argsort(-ubx[xs], kind="stable")]
        SYa, CYa = SY[ys], CY[ys]
        if xs.size == 0 or ys.size == 0:
            self.pruned += 1
            local[rem] = self.cheapest[rem]
            return
        # the Y combinations in groups by the candidate of Y's first camera, and those
        # in subgroups by the second camera's, each with its point-wise best: a pair
        # (x, y) is worth evaluating only when x with the best of y's group, then of
        # y's subgroup, beats the incumbent (the groups stay as they are when ys
        # shrinks below: a maximum over more combinations still bounds)
        g1, g2 = KY.leading_digits(ys)
        gy, MG = self._group_max(SYa, g1)
        sy, MS = self._group_max(SYa, g1 * (int(g2.max()) + 1) + g2)
        parent = np.zeros(MS.shape[0], dtype=np.int64)
        parent[sy] = gy
        # a bound and the pair values are sums of the same weights in different
        # orders: they may differ by rounding, so the groups are judged with a guard
        guard = 64 * np.finfo(float).eps * float(np.abs(w).sum())
        n_p = SX.shape[1]
        n_g = max(1, self.pair_elems // (MG.shape[0] * n_p))  # xs per group-bound block
        t = 0
        while t < xs.size and ys.size:
            if ubx[xs[t]] <= bar:
                break
            self.nodes += 1
            if self.out_of_work() or (self.nodes % 8 == 0 and self.clock_out()):
                break
            keep = uby[ys] > bar
            if not keep.all():
                ys, SYa, CYa, gy, sy = ys[keep], SYa[keep], CYa[keep], gy[keep], sy[keep]
                if ys.size == 0:
                    break
            blk = xs[t:t + n_g]
            t += n_g
            blk = blk[ubx[blk] > bar]
            g_live = self._pair_values(TX, SX, blk, MG, w) > bar - guard
            has = g_live.any(axis=1)
            blk, g_live = blk[has], g_live[has]
            u = 0
            while u < blk.size:
                # the xs of this block with a group left, against their groups'
                # subgroups, then the ys of the subgroups left
                live = g_live[u].copy()
                v = u + 1
                while v < blk.size and v - u < 64:
                    nxt = live | g_live[v]
                    if (v + 1 - u) * np.count_nonzero(nxt[parent]) * n_p > self.pair_elems:
                        break
                    live = nxt
                    v += 1
                sub = blk[u:v]
                u = v
                sub = sub[ubx[sub] > bar]
                subs = np.flatnonzero(live[parent])
                if sub.size == 0 or subs.size == 0:
                    continue
                s_live = np.zeros(MS.shape[0], dtype=bool)
                s_live[subs] = (self._pair_values(TX, SX, sub, MS[subs], w)
                                > bar - guard).any(axis=0)
                yl = np.flatnonzero(s_live[sy])
                if yl.size == 0:
                    continue
                self.nodes += 1
                vals = self._pair_values(TX, SX, sub, SYa if yl.size == ys.size else SYa[yl], w)
                vals[CYa[yl][None, :] > D[sub][:, None]] = -np.inf
                q = int(vals.argmax())
                qx, qy = divmod(q, yl.size)
                if vals[qx, qy] > bar:
                    local[rem[X]] = KX[sub[qx]]
                    local[rem[Y]] = KY[ys[yl[qy]]]
                    self.offer(const + float(vals[qx, qy]), local)
                    bar = self.best_obj + self.tie - const
        self.pruned += 1
        local[rem] = self.cheapest[rem]
