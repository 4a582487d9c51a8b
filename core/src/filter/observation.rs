//! Observation models (eq:pf_observation_model_markers and its edge twin,
//! eq:pf_observation_model_markers_DNN), as log-likelihoods.
//!
//! Each returns `ln P` up to a constant shared by all particles. The sums of
//! clipped Gaussians are evaluated relative to their largest term, so nothing
//! underflows even in f32; the filter adds these logs to log-weights.

use super::config::KeypointCombination;
use crate::camera::HoughLine;
use crate::Real;

/// Result of one association.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Association<T> {
    /// `ln P` of the observation model (up to a constant).
    pub log_likelihood: T,
    /// `|A|`: the number of associated pairs.
    pub associated: usize,
}

/// Greedy association in cost order (the paper's matching): repeatedly take
/// the cheapest remaining (detection, model) pair with cost at most `max_cost`,
/// then drop that detection and that model feature. `model[i] = None` marks a
/// model feature with no image (behind the camera). Calls `on_pair(cost)` per pair.
///
/// The gate leaves few pairs (about one per detection), so the pairs under
/// it are collected once, sorted by (cost, detection, model) and taken in
/// that order: the same pairs, in the same order, as scanning all pairs for
/// the cheapest each round, at a fraction of the cost evaluations. More
/// than [`GATED`] pairs under the gate fall back to that scan.
fn greedy<D, M, T: Real>(
    detections: &[D],
    model: &[Option<M>],
    cost: impl Fn(&D, &M) -> T,
    max_cost: T,
    on_pair: impl FnMut(T),
) -> usize {
    let mut gated: Gated<T> = heapless::Vec::new();
    let mut overflow = false;
    for (k, d) in detections.iter().enumerate() {
        for (i, m) in model.iter().enumerate() {
            let Some(m) = m else { continue };
            let c = cost(d, m);
            if c <= max_cost && gated.push((c, k as u8, i as u8)).is_err() {
                overflow = true;
            }
        }
    }
    if overflow {
        greedy_scan(detections.len(), model.len(), |k, i| match (detections.get(k), model.get(i)) {
            (Some(d), Some(Some(m))) => cost(d, m),
            _ => max_cost + max_cost + T::one(),
        }, max_cost, on_pair)
    } else {
        greedy_gated(&mut gated, on_pair)
    }
}

/// The pairs under the gate, `(cost, detection, model feature)`.
pub(super) type Gated<T> = heapless::Vec<(T, u8, u8), GATED>;

/// [`greedy`] on the pairs under the gate, collected by the caller: sorts
/// them by cost (stable, so ties keep detection-major order) and takes each
/// pair whose detection and model feature are both still free.
pub(super) fn greedy_gated<T: Real>(gated: &mut Gated<T>, mut on_pair: impl FnMut(T)) -> usize {
    let (mut det_taken, mut mod_taken) = (0u64, 0u64);
    let mut count = 0;
    insertion_sort(gated.as_mut_slice(), |a, b| a.0 < b.0);
    for &(c, k, i) in gated.iter() {
        if det_taken & (1 << k) != 0 || mod_taken & (1 << i) != 0 {
            continue;
        }
        det_taken |= 1 << k;
        mod_taken |= 1 << i;
        count += 1;
        on_pair(c);
    }
    count
}

/// Sorts a handful of entries by `less`, stably, in place: no allocation
/// and, unlike the slice sorts, no panic path (the firmware's link checks).
pub(super) fn insertion_sort<E>(g: &mut [E], less: impl Fn(&E, &E) -> bool) {
    for j in 1..g.len() {
        let mut i = j;
        while i > 0 && less(&g[i], &g[i - 1]) {
            g.swap(i, i - 1);
            i -= 1;
        }
    }
}

/// [`greedy`] when more than [`GATED`] pairs pass the gate: scans all
/// pairs for the cheapest free one, round after round. `cost(k, i)` is the
/// cost of detection k against model feature i (above `max_cost` when the
/// feature has no image).
pub(super) fn greedy_scan<T: Real>(
    detections: usize,
    model: usize,
    cost: impl Fn(usize, usize) -> T,
    max_cost: T,
    mut on_pair: impl FnMut(T),
) -> usize {
    let (mut det_taken, mut mod_taken) = (0u64, 0u64);
    let mut count = 0;
    loop {
        let mut best: Option<(usize, usize, T)> = None;
        for k in 0..detections.min(64) {
            if det_taken & (1 << k) != 0 {
                continue;
            }
            for i in 0..model.min(64) {
                if mod_taken & (1 << i) != 0 {
                    continue;
                }
                let c = cost(k, i);
                if c <= max_cost && best.is_none_or(|(_, _, b)| c < b) {
                    best = Some((k, i, c));
                }
            }
        }
        let Some((k, i, c)) = best else { return count };
        det_taken |= 1 << k;
        mod_taken |= 1 << i;
        count += 1;
        on_pair(c);
    }
}

/// Room for pairs under the gate in [`greedy`]'s fast path.
pub(super) const GATED: usize = 48;

/// `ln( (n - |A|) e^{-C_max} + sum_{A} e^{-C} )`, evaluated from the smallest cost.
pub(super) fn clipped_gaussian_sum<T: Real>(n_model: usize, costs: &[T], max_cost: T) -> T {
    let cmin = costs.iter().copied().fold(max_cost, |a, b| if b < a { b } else { a });
    let floor = T::of(n_model.saturating_sub(costs.len()) as f64) * (cmin - max_cost).fast_exp();
    let sum = costs.iter().fold(floor, |s, &c| s + (cmin - c).fast_exp());
    sum.fast_ln() - cmin
}

/// Greedy association, then the clipped Gaussian sum with the
/// `(n - |A|)` floor, n being all model features (with or without an image).
fn clipped_association<D, M, T: Real>(
    detections: &[D],
    projected: &[Option<M>],
    cost: impl Fn(&D, &M) -> T,
    max_cost: T,
) -> Association<T> {
    let mut costs = [T::zero(); 64];
    let mut n = 0;
    // Pairs are at most min(detections, model features) <= MAX_POINTS < 64.
    let associated = greedy(detections, projected, cost, max_cost, |c| {
        if let Some(slot) = costs.get_mut(n) {
            *slot = c;
            n += 1;
        }
    });
    let costs = costs.get(..n).unwrap_or(&[]);
    Association { log_likelihood: clipped_gaussian_sum(projected.len(), costs, max_cost), associated }
}

/// Cost of a detected point against a projected one: `gamma |m - m^|^2`.
#[inline]
pub fn point_cost<T: Real>(gamma: T, m: &[T; 2], p: &[T; 2]) -> T {
    let (du, dv) = (m[0] - p[0], m[1] - p[1]);
    gamma * (du * du + dv * dv)
}

/// Cost of a detected line against a projected one:
/// `gamma_rho |rho - rho^| + gamma_phi |phi - phi^|`, minimised over the two
/// names of the projected line, `(rho^, phi^)` and `(-rho^, phi^ -+ pi)`. Both
/// lines have `phi` in `[0, pi)`, so the second name is `pi - |dphi|` away:
/// the cost is continuous where `phi` wraps at 0 / pi.
#[inline]
pub fn edge_cost<T: Real>(gamma_rho: T, gamma_phi: T, m: &HoughLine<T>, p: &HoughLine<T>) -> T {
    let dphi = (m.phi - p.phi).abs();
    let same = gamma_rho * (m.rho - p.rho).abs() + gamma_phi * dphi;
    let flipped = gamma_rho * (m.rho + p.rho).abs() + gamma_phi * (T::pi() - dphi);
    if flipped < same {
        flipped
    } else {
        same
    }
}

/// Unlabelled points (eq:pf_observation_model_markers) for one camera.
///
/// `projected[i]` is model point i's pixel, or `None` if it has none; the
/// floor counts all `projected.len()` model points (the paper's n_m).
/// At most 64 detections and 64 model points.
pub fn points<T: Real>(
    gamma: T,
    max_cost: T,
    detections: &[[T; 2]],
    projected: &[Option<[T; 2]>],
) -> Association<T> {
    clipped_association(detections, projected, |d, p| point_cost(gamma, d, p), max_cost)
}

/// Cylinder edges for one camera: the edge twin of eq:pf_observation_model_markers,
/// with [`edge_cost`]; the floor counts all model edges (n_l).
pub fn edges<T: Real>(
    gamma_rho: T,
    gamma_phi: T,
    max_cost: T,
    detections: &[HoughLine<T>],
    projected: &[Option<HoughLine<T>>],
) -> Association<T> {
    clipped_association(detections, projected, |d, p| edge_cost(gamma_rho, gamma_phi, d, p), max_cost)
}

/// Labelled keypoints (eq:pf_observation_model_markers_DNN) for one camera:
/// `ln sum_k eta_k exp(-gamma |m_k - m^_k|)` over detections whose id has a
/// projection. Each term's exponent is clipped at `max_cost` (and a keypoint
/// with no image counts as clipped), so a particle far off keeps a finite,
/// lowest likelihood instead of `-inf`. `pairs` yields
/// `(detected pixel, confidence, projected pixel or None)`.
/// [`KeypointCombination::Product`] instead gives `-sum_k eta_k c_k` with the
/// same clipped costs.
pub fn keypoints<T: Real>(
    gamma: T,
    max_cost: T,
    combination: KeypointCombination,
    pairs: impl Iterator<Item = ([T; 2], T, Option<[T; 2]>)> + Clone,
) -> Association<T> {
    let cost = |m: &[T; 2], p: Option<[T; 2]>| match p {
        Some(p) => {
            let c = gamma * point_cost(T::one(), m, &p).sqrt();
            if c < max_cost {
                c
            } else {
                max_cost
            }
        }
        None => max_cost,
    };
    if combination == KeypointCombination::Product {
        let (mut log_likelihood, mut associated) = (T::zero(), 0);
        for (m, eta, p) in pairs {
            associated += usize::from(p.is_some());
            log_likelihood -= eta * cost(&m, p);
        }
        return Association { log_likelihood, associated };
    }
    let cmin = pairs.clone().fold(max_cost, |a, (m, _, p)| {
        let c = cost(&m, p);
        if c < a {
            c
        } else {
            a
        }
    });
    let mut associated = 0;
    let mut sum = T::zero();
    for (m, eta, p) in pairs {
        if p.is_some() {
            associated += 1;
        }
        sum += eta * (cmin - cost(&m, p)).fast_exp();
    }
    Association { log_likelihood: sum.fast_ln() - cmin, associated }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn greedy_takes_cheapest_first_and_gates() {
        // Detection 0 is 1 px from model 0 and 2 px from model 1; detection 1
        // is 1.5 px from model 1. A false detection far away is gated out.
        let dets = [[10.0, 10.0], [12.5, 10.0], [100.0, 100.0]];
        let model = [Some([11.0, 10.0]), Some([14.0, 10.0]), None];
        let a = points(1.0, 4.0, &dets, &model);
        assert_eq!(a.associated, 2);
        // Independent value: n_m = 3, A = {(0,0): 1, (1,1): 2.25}.
        let expect = ((-1.0f64).exp() + (-2.25f64).exp() + 1.0 * (-4.0f64).exp()).ln();
        assert!((a.log_likelihood - expect).abs() < 1e-12);
    }

    #[test]
    fn no_underflow_in_f32() {
        // Costs near the gate of 700 would underflow exp() in f32 (e^-700 = 0).
        let dets = [[0.0f32, 0.0]];
        let model = [Some([26.0f32, 0.0])];
        let a = points(1.0, 700.0, &dets, &model);
        assert!(a.log_likelihood.is_finite());
        assert!((a.log_likelihood + 676.0).abs() < 1e-3);
    }

    #[test]
    fn edge_cost_is_continuous_across_the_wrap() {
        let pi = core::f64::consts::PI;
        // The same physical line named just below pi and just above 0.
        let a = HoughLine { rho: 50.0, phi: pi - 1e-4 };
        let b = HoughLine::normalized(50.0, pi + 1e-4);
        assert!(b.phi < 1e-3 && b.rho < 0.0);
        let c = edge_cost(0.1, 40.0, &a, &b);
        assert!(c < 40.0 * 3e-4, "cost {c}");
        assert_eq!(edge_cost(0.1, 40.0, &a, &b), edge_cost(0.1, 40.0, &b, &a));
    }

    #[test]
    fn keypoints_weight_by_confidence() {
        let near = ([0.0, 0.0], 0.9, Some([1.0, 0.0]));
        let far = ([0.0, 0.0], 0.1, Some([50.0, 0.0]));
        let a = keypoints(1.0, 100.0, KeypointCombination::Sum, [near, far].into_iter());
        let expect = (0.9 * (-1.0f64).exp() + 0.1 * (-50.0f64).exp()).ln();
        assert!((a.log_likelihood - expect).abs() < 1e-12);
        let missing: ([f64; 2], f64, Option<[f64; 2]>) = ([0.0, 0.0], 1.0, None);
        let b = keypoints(1.0, 100.0, KeypointCombination::Sum, [missing].into_iter());
        assert!((b.log_likelihood + 100.0).abs() < 1e-12);
    }

    #[test]
    fn product_keypoints_need_every_keypoint_to_fit() {
        // Hypothesis A fits both keypoints to 1 px; B fits one exactly and
        // misses the other by 3 px. The sum prefers B, the product A.
        let a = [([0.0, 0.0], 1.0, Some([1.0, 0.0])), ([10.0, 0.0], 1.0, Some([11.0, 0.0]))];
        let b = [([0.0, 0.0], 1.0, Some([0.0, 0.0])), ([10.0, 0.0], 1.0, Some([13.0, 0.0]))];
        type Pairs = [([f64; 2], f64, Option<[f64; 2]>)];
        let ll = |c, h: &Pairs| keypoints(5.0, 50.0, c, h.iter().copied()).log_likelihood;
        assert!(ll(KeypointCombination::Sum, &b) > ll(KeypointCombination::Sum, &a));
        assert!(ll(KeypointCombination::Product, &a) > ll(KeypointCombination::Product, &b));
        // Product: -(sum of confidence-weighted costs) = -(5 + 5) for A.
        assert!((ll(KeypointCombination::Product, &a) + 10.0).abs() < 1e-12);
    }
}
