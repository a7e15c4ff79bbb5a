//! What accuracy costs: the Pareto front of (cost, error) points, the settings no other setting
//! beats on both.

/// The points of `points` (cost, error) that no other point beats on both (lower or equal cost
/// and error, one strictly lower), ordered by cost. Points with a non-finite coordinate are
/// left out.
pub fn pareto_front(points: &[(f64, f64)]) -> Vec<(f64, f64)> {
    let mut finite: Vec<(f64, f64)> = points
        .iter()
        .copied()
        .filter(|(c, e)| c.is_finite() && e.is_finite())
        .collect();
    finite.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    let mut front: Vec<(f64, f64)> = Vec::new();
    for p in finite {
        // Sorted by cost: a point is on the front when its error is below every cheaper one's.
        if front.last().is_none_or(|last| p.1 < last.1) {
            front.push(p);
        }
    }
    front
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_front_keeps_only_undominated_points_in_cost_order() {
        let points = [
            (4.0, 0.1),
            (1.0, 1.0),
            (2.0, 1.5), // dominated by (1, 1)
            (8.0, 0.1), // dominated by (4, 0.1)
            (2.0, 0.5),
            (f64::NAN, 0.0),
            (16.0, 0.0),
        ];
        assert_eq!(
            pareto_front(&points),
            vec![(1.0, 1.0), (2.0, 0.5), (4.0, 0.1), (16.0, 0.0)]
        );
        assert!(pareto_front(&[]).is_empty());
    }
}
