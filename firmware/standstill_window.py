"""The standstill window's O(1) statistics (paper eqs. 7-8), a base class of `standstill.Channel`.

Two sets of sums over the ring of raw counts, both of deviations from an anchor count (DESIGN.md,
"Integer numerics"):
- coarse: S1, S2 quantised by `shift`, clamped at `dmax` (eq. 9 as n*S2 - S1^2 < var_limit), and
  S1f unquantised (the mean); a sample farther than dmax from the anchor becomes the anchor (O(n)
  rebuild, only on a jump of about dmax * 2^shift);
- fine: S1, S2 and U = sum (2i-(n-1)) d_i quantised by `fshift`, clamped at `fdmax`, giving the
  detrended n*SS (`resid`) and the fitted line's end minus the mean (`trend`); re-anchored at most
  once per window.
Everything here is small-integer arithmetic and allocates nothing. `Channel._refresh` chooses
shift/dmax/fshift/fdmax (floats, when parameters change) and calls `_rebuild`/`_rebuild_fine`.
Importable alone on CPython and MicroPython.
"""

_SMALL_MAX = 0x3FFFFFFF


class Window:
    """Ring of raw counts with coarse and fine running sums; `n`, `ring`, `shift`, `dmax`, `fshift`,
    `fdmax` are set by the subclass (`standstill.Channel`) before the first sample."""

    def _reset_window(self, anchor):
        self.pos = 0
        self.count_in = 0
        self.anchor = anchor
        self.s1 = 0
        self.s2 = 0
        self.s1f = 0
        self.n_far = 0
        self._reset_fine(anchor)

    def _reset_fine(self, anchor):
        self.fanchor = anchor
        self.fs1 = self.fs2 = self.fu = self.f_far = 0
        self.f_age = 0

    def _fdev(self, raw):
        """Fine deviation of a sample from the fine anchor, clamped at fdmax (far ones counted)."""
        d = (raw - self.fanchor) >> self.fshift
        fd = self.fdmax
        if d > fd:
            return fd + 1
        if d < -fd:
            return -fd - 1
        return d

    def _rebuild_fine(self, anchor):
        """Re-anchor the fine sums and recompute them oldest to newest: O(n), rate-limited."""
        ring, n, count_in = self.ring, self.n, self.count_in
        self._reset_fine(anchor)
        start = self.pos - count_in
        for j in range(count_in):
            self._fine_add(self._fdev(ring[(start + j) % n]), j)

    def _fine_add(self, d, i):
        """Add the fine deviation d at window index i (0 = oldest) to S1, S2, U = sum (2i-(n-1)) d."""
        fd = self.fdmax
        if d > fd or d < -fd:
            self.f_far += 1
        self.fs1 += d
        self.fs2 += d * d
        self.fu += (2 * i - self.n + 1) * d

    def _fine_slide(self, d0, d):
        """Full window: drop the oldest (d0), shift every index down by one, add the newest (d)."""
        n1 = self.n - 1
        fd = self.fdmax
        if d0 > fd or d0 < -fd:
            self.f_far -= 1
        if d > fd or d < -fd:
            self.f_far += 1
        s1 = self.fs1 - d0
        self.fu += n1 * d0 - 2 * s1 + n1 * d
        self.fs1 = s1 + d
        self.fs2 += d * d - d0 * d0

    def _fine_stats(self):
        """Detrended n*SS (resid, fine quanta^2) and the fitted line's end offset (trend, counts)."""
        n, s1, u = self.n, self.fs1, self.fu
        a = u // n  # u / sqrt(n^2 - 1) to within 1/n^2
        r = n * self.fs2 - s1 * s1 - 3 * a * a
        self.resid = r if r > 0 else 0
        self.trend = ((3 * u) // (n * (n + 1))) << self.fshift

    def _rebuild(self, anchor):
        """Re-anchor and recompute the sums from the ring: O(n), only on a far jump or a new shift."""
        ring, n, count_in = self.ring, self.n, self.count_in
        pos = self.pos
        self.anchor = anchor
        self.s1 = self.s2 = self.s1f = self.n_far = 0
        for j in range(count_in):
            self._add(ring[(pos - 1 - j) % n], 1)

    def _add(self, raw, sign):
        """Add (sign 1) or remove (sign -1) one sample's deviation from the sums."""
        shift, dmax = self.shift, self.dmax
        d = (raw >> shift) - (self.anchor >> shift)
        f = raw - self.anchor
        if d > dmax or d < -dmax:
            self.n_far += sign
            d = dmax if d > 0 else -dmax
            f = (dmax + 1) << shift if d > 0 else -((dmax + 1) << shift)
        self.s1 += sign * d
        self.s2 += sign * d * d
        self.s1f += sign * f

    def _push(self, raw):
        d = (raw >> self.shift) - (self.anchor >> self.shift)
        count_in = self.count_in
        if count_in == 0:
            self.fanchor = raw
        fdn = self._fdev(raw)
        if count_in == self.n:
            self._fine_slide(self._fdev(self.ring[self.pos]), fdn)
        else:
            self._fine_add(fdn, count_in)
        if self.f_age < _SMALL_MAX:
            self.f_age += 1
        if count_in == 0 or d > self.dmax or d < -self.dmax:
            self._store(raw)
            self._rebuild(raw)  # newest sample far from the anchor: it becomes the anchor
            return
        if count_in == self.n:
            self._add(self.ring[self.pos], -1)
        self._store(raw)
        self._add(raw, 1)

    def _store(self, raw):
        n = self.n
        if self.count_in < n:
            self.count_in += 1
        self.ring[self.pos] = raw
        self.pos = (self.pos + 1) % n

    def window_mean(self):
        """Mean count of a full window (eq. 7), rounded; 0 if the window is not full or spans far."""
        if self.count_in < self.n or self.n_far:
            return 0
        s1f, n = self.s1f, self.n
        return self.anchor + (s1f + n // 2) // n

    def still(self):
        """Eq. (9) s < alpha on the full window, in quantised counts: n S2 - S1^2 < var_limit."""
        if self.count_in < self.n or self.n_far:
            return False
        return self.n * self.s2 - self.s1 * self.s1 < self.var_limit
