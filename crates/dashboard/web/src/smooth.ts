// Debiased exponential moving average (TensorBoard's corrected rule, its PR #639):
//   s_t = β·s_{t−1} + (1 − β)·x_t, shown as s_t / (1 − β^t),
// so the first points are not pulled towards 0. With uneven steps each point's weight is
// raised to the gap over the series' median gap, so a sparse stretch is not over-smoothed.

export function debiasedEma(xs: readonly number[], ys: readonly (number | null)[], beta: number): (number | null)[] {
  if (beta <= 0) return ys.slice();
  const gaps: number[] = [];
  for (let i = 1; i < xs.length; i++) gaps.push(xs[i] - xs[i - 1]);
  gaps.sort((a, b) => a - b);
  const unit = gaps.length ? Math.max(gaps[gaps.length >> 1], Number.EPSILON) : 1;
  const out: (number | null)[] = [];
  let s = 0;
  let debias = 1; // β^t over the points so far
  for (let i = 0; i < ys.length; i++) {
    const y = ys[i];
    if (y === null || !Number.isFinite(y)) {
      out.push(null);
      continue;
    }
    const b = i === 0 ? beta : Math.pow(beta, Math.max((xs[i] - xs[i - 1]) / unit, 0));
    s = b * s + (1 - b) * y;
    debias *= b;
    out.push(s / (1 - debias));
  }
  return out;
}
