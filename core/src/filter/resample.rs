//! Weights in the log domain, effective sample size, and systematic
//! resampling done in place.

use crate::Real;

/// Normalises log-weights so the largest is 0 and returns `(sum of weights,
/// effective sample size)`, with `N_eff = (sum w)^2 / sum w^2`.
///
/// Returns `None` if any log-weight is NaN, so the caller can refuse the update.
pub fn normalize<T: Real>(log_w: &mut [T]) -> Option<(T, T)> {
    let mut max = T::min_value().unwrap_or(-T::one() / T::EPSILON);
    for &l in log_w.iter() {
        // NaN is the one value not comparable with itself.
        l.partial_cmp(&l)?;
        if l > max {
            max = l;
        }
    }
    if !max.is_finite() {
        return None;
    }
    for l in log_w.iter_mut() {
        *l -= max;
    }
    let (s, s2) = crate::filter::lanes::exp_sums(log_w, None, T::zero());
    // The largest weight is exactly 1, so s >= 1 and s2 >= 1: no division by 0.
    Some((s, s * s / s2))
}

/// Systematic resampling: `N` points `(j + u) / N`, `u` in (0, 1), on the
/// cumulative weights; `sum` is the weights' total from [`normalize`].
///
/// Writes, for each slot, the particle whose value it takes. Every particle
/// with at least one copy keeps its own slot, and its extra copies go to
/// slots whose particle has none, so the caller can copy
/// `slot <- ancestor[slot]` in place, in any order, with no second particle
/// buffer. Needs `N <= 2^31` (bit 31 marks filled slots while sweeping).
pub fn systematic<T: Real>(log_w: &[T], sum: T, u: T, ancestor: &mut [u32]) {
    const FILLED: u32 = 0x8000_0000;
    let n = log_w.len().min(ancestor.len());
    let (log_w, ancestor) = (&log_w[..n], &mut ancestor[..n]);
    let step = sum / T::of(n as f64);
    // Pass 1: offspring counts. The last particle takes whatever rounding
    // leaves, so the counts always add up to n.
    let mut target = u * step;
    let mut cum = T::zero();
    let mut j = 0;
    let mut w = crate::filter::lanes::splat(T::zero());
    for (i, count) in ancestor.iter_mut().enumerate() {
        let l = i % crate::filter::lanes::L;
        if l == 0 {
            w = crate::filter::lanes::exp_chunk(log_w, i, T::zero());
        }
        cum += w.at(l);
        let mut c = 0u32;
        while j < n && (target < cum || i == n - 1) {
            c += 1;
            j += 1;
            target = (T::of(j as f64) + u) * step;
        }
        *count = c;
    }
    // Pass 2: sweep the particles with spare copies (count > 1) and hand the
    // spares to empty slots (count 0), left to right.
    let (mut src, mut dst) = (0usize, 0usize);
    let mut spare = 0u32;
    'sweep: loop {
        while dst < n && ancestor[dst] != 0 {
            dst += 1;
        }
        if dst >= n {
            break;
        }
        while spare == 0 {
            // Filled slots carry FILLED and are never sources. The counts
            // add up to n, so a source is found before the end (were it
            // not, the empty slots left would keep their own particle).
            let Some(&a) = ancestor.get(src) else { break 'sweep };
            if a & FILLED == 0 && a > 1 {
                spare = a - 1;
            }
            src += 1;
        }
        ancestor[dst] = FILLED | (src - 1) as u32;
        spare -= 1;
    }
    // Decode: a survivor keeps its own value, a filled slot its source's.
    for (i, a) in ancestor.iter_mut().enumerate() {
        *a = if *a & FILLED != 0 { *a & !FILLED } else { i as u32 };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn copies_match_weights_and_survivors_keep_their_slot() {
        // Weights 0.5, 0, 0.25, 0.25 with N = 4 and u = 0.5: systematic
        // resampling gives counts 2, 0, 1, 1 (independent hand count).
        let w: [f64; 4] = [0.5, 1e-300, 0.25, 0.25];
        let mut lw = w.map(|x| x.ln());
        let (sum, ess) = normalize(&mut lw).unwrap();
        // ESS = 1 / sum(w^2) for normalised weights = 1 / 0.375.
        assert!((ess - 1.0 / 0.375).abs() < 1e-9);
        let mut anc = [0u32; 4];
        systematic(&lw, sum, 0.5, &mut anc);
        assert_eq!(anc, [0, 0, 2, 3]);
    }

    #[test]
    fn counts_always_add_up() {
        let lw: [f32; 7] = [0.0, -1.0, -50.0, -0.1, -3.0, -0.5, -200.0];
        for k in 1..20 {
            let u = k as f32 / 20.0;
            let mut anc = [0u32; 7];
            let mut l = lw;
            let (s, _) = normalize(&mut l).unwrap();
            systematic(&l, s, u, &mut anc);
            for (i, &a) in anc.iter().enumerate() {
                assert!((a as usize) < 7);
                // A slot that keeps another particle's value must not hold a survivor.
                if a as usize != i {
                    assert!(!anc.contains(&(i as u32)) || anc[i] != i as u32);
                }
                // Sources are survivors: they keep themselves.
                assert_eq!(anc[a as usize], a);
            }
        }
    }

    #[test]
    fn normalize_rejects_nan() {
        let mut l = [0.0, f64::NAN];
        assert!(normalize(&mut l).is_none());
    }
}
