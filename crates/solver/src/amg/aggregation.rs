//! Pairwise aggregation (Notay 2010) and the bookkeeping of aggregates:
//! each aggregate's rows, and each key's aggregate for `reuse`.

use super::csr::Csr;
use super::UNSET;

/// Strength threshold of the pairwise aggregation (Notay 2010 uses 0.25).
const STRONG: f64 = 0.25;

/// The rows of each of `nc` aggregates, ascending, by counting sort:
/// members[start[g] .. start[g + 1]] are the rows i with agg[i] = g (rows
/// without an aggregate, UNSET, are in none).
pub(super) fn index_members(
    agg: &[u32],
    nc: usize,
    start: &mut Vec<usize>,
    members: &mut Vec<u32>,
) {
    start.clear();
    start.resize(nc + 1, 0);
    for &g in agg.iter().filter(|&&g| (g as usize) < nc) {
        start[g as usize + 1] += 1;
    }
    for g in 0..nc {
        start[g + 1] += start[g];
    }
    members.clear();
    members.resize(start[nc], 0);
    // start[g] serves as aggregate g's cursor, which leaves it at start[g +
    // 1]; the shift afterwards restores the starts.
    for (i, &g) in agg.iter().enumerate() {
        if (g as usize) < nc {
            members[start[g as usize]] = i as u32;
            start[g as usize] += 1;
        }
    }
    for g in (1..=nc).rev() {
        start[g] = start[g - 1];
    }
    start[0] = 0;
}

/// `key`'s aggregate at the last full set-up (`UNSET`: it was no row then).
#[inline]
pub(super) fn aggregate_of(key: u32, agg_of_key: &[u32]) -> u32 {
    agg_of_key.get(key as usize).copied().unwrap_or(UNSET)
}

/// Pairwise aggregation of `a` into `agg` (row -> pair index); returns the
/// number of pairs (singletons included). Rows are visited in order and each
/// pairs with its unpaired strongest negative coupling (the smallest column
/// on a tie), so the result is a function of the matrix alone.
pub(super) fn pairwise(a: &Csr, agg: &mut Vec<u32>) -> usize {
    let n = a.rows();
    agg.clear();
    agg.resize(n, UNSET);
    let mut pairs = 0u32;
    for i in 0..n {
        if agg[i] != UNSET {
            continue;
        }
        let row = a.indptr[i]..a.indptr[i + 1];
        let strongest = row
            .clone()
            .filter(|&k| a.col[k] as usize != i)
            .map(|k| -a.val[k])
            .fold(0.0, f64::max);
        let mut best: Option<(f64, usize)> = None;
        if strongest > 0.0 {
            for k in row {
                let j = a.col[k] as usize;
                let w = -a.val[k];
                if j == i || agg[j] != UNSET || w < STRONG * strongest {
                    continue;
                }
                if best.is_none_or(|(bw, bj)| w > bw || (w == bw && j < bj)) {
                    best = Some((w, j));
                }
            }
        }
        agg[i] = pairs;
        if let Some((_, j)) = best {
            agg[j] = pairs;
        }
        pairs += 1;
    }
    pairs as usize
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn members_list_each_aggregates_rows_in_ascending_order() {
        let agg = [2, 0, UNSET, 2, 1, 0, 2, UNSET];
        let (mut start, mut members) = (vec![7], vec![9, 9]);
        index_members(&agg, 3, &mut start, &mut members);
        assert_eq!(start, [0, 2, 3, 6]);
        assert_eq!(members, [1, 5, 4, 0, 3, 6]);
        // An aggregate without rows has an empty range.
        index_members(&[1, 1], 3, &mut start, &mut members);
        assert_eq!(start, [0, 0, 2, 2]);
        assert_eq!(members, [0, 1]);
    }
}
