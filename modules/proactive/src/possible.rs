//! The set of possible intentions Γ by the largest gap (5.7).

/// Finds Γ: sorts the PDFI ascending, takes the largest difference of neighbours and returns the
/// intentions above it, or nothing when that difference is below `thresh_max_diff`.
///
/// SPEC-NOTES 5.7: `j` runs over all `N-1` neighbour pairs (the thesis prints `N-2`), and Γ is
/// the top `N - m` of the ascending list. Ties between equal gaps go to the lowest gap, so a
/// plateau of equal top values stays together in Γ. `order` is scratch space (kept to avoid
/// allocating each cycle); `gamma` receives intention indices, most probable first.
pub fn possible_intentions(
    p: &[f64],
    thresh_max_diff: f64,
    order: &mut Vec<usize>,
    gamma: &mut Vec<usize>,
) {
    gamma.clear();
    let n = p.len();
    if n < 2 {
        gamma.extend(0..n);
        return;
    }
    order.clear();
    order.extend(0..n);
    // Step 1: ascending, remembering the identity; equal values keep their index order.
    order.sort_by(|a, b| p[*a].total_cmp(&p[*b]).then(a.cmp(b)));
    // Steps 2-3: position m (1-based) of the largest difference delta_m = p(~i_{m+1}) - p(~i_m).
    let mut best_m = 0;
    let mut best = f64::NEG_INFINITY;
    for j in 0..n - 1 {
        let d = p[order[j + 1]] - p[order[j]];
        if d > best {
            best = d;
            best_m = j + 1;
        }
    }
    // Step 4.
    if best < thresh_max_diff {
        return;
    }
    gamma.extend(order[best_m..].iter().rev());
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn gamma(p: &[f64], th: f64) -> Vec<usize> {
        let (mut o, mut g) = (vec![], vec![]);
        possible_intentions(p, th, &mut o, &mut g);
        g
    }

    #[test]
    fn figure_5_5_gives_i3_and_i4() {
        // Fig. 5.5(a) is missing from the text; a PDFI of its shape: i3 and i4 clearly above
        // the rest. The result must be {i3, i4} (0-based 2 and 3), as the thesis states.
        let p = [0.08, 0.05, 0.33, 0.36, 0.1, 0.08];
        let mut g = gamma(&p, 1.0 / 12.0);
        assert_eq!(g, vec![3, 2]);
        g.sort();
        assert_eq!(g, vec![2, 3]);
    }

    #[test]
    fn flat_pdfi_has_no_possible_intention() {
        let p = [0.17, 0.16, 0.17, 0.16, 0.17, 0.17];
        assert!(gamma(&p, 1.0 / 12.0).is_empty());
    }

    #[test]
    fn single_dominant_intention() {
        let p = [0.02, 0.02, 0.02, 0.02, 0.9, 0.02];
        assert_eq!(gamma(&p, 1.0 / 12.0), vec![4]);
    }

    #[test]
    fn last_pair_counts() {
        // The largest gap is between the two smallest values (j = 1); with the thesis' N-2 range
        // it would still be seen, but the gap between the top two (j = N-1) must be seen as well.
        let p = [0.1, 0.1, 0.8];
        assert_eq!(gamma(&p, 1.0 / 6.0), vec![2]);
    }

    proptest! {
        #[test]
        fn gamma_is_the_top_of_the_pdfi(raw in proptest::collection::vec(0.0f64..1.0, 2..30)) {
            let s: f64 = raw.iter().sum::<f64>().max(1e-9);
            let p: Vec<f64> = raw.iter().map(|x| x / s).collect();
            let g = gamma(&p, 1.0 / (2.0 * p.len() as f64));
            prop_assert!(g.len() < p.len());
            if let Some(min_in) = g.iter().map(|i| p[*i]).reduce(f64::min) {
                for (j, v) in p.iter().enumerate() {
                    if !g.contains(&j) {
                        prop_assert!(*v <= min_in);
                    }
                }
            }
        }
    }
}
