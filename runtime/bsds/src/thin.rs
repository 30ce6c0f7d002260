//! Morphological thinning exactly as MATLAB's `bwmorph(bw, 'thin', Inf)`: the two-subiteration
//! parallel algorithm of Lam, Lee and Suen (1992, p. 879), repeated until nothing changes.
//! Pixels outside the image count as background.

use crate::map::BinaryMap;

/// Neighbour bit `k` (x1..x8 as bits 0..7): E, NE, N, NW, W, SW, S, SE.
const OFFSETS: [(isize, isize); 8] = [(1, 0), (1, -1), (0, -1), (-1, -1), (-1, 0), (-1, 1), (0, 1), (1, 1)];

/// Deletion tables for the two subiterations, indexed by the 8-neighbour bit pattern.
fn tables() -> [[bool; 256]; 2] {
    let mut t = [[false; 256]; 2];
    // n is the neighbour pattern the entry is for, not only its index.
    #[allow(clippy::needless_range_loop)]
    for n in 0..256usize {
        let x = |i: usize| (n >> ((i - 1) % 8)) & 1 == 1; // x(1..=9), x9 = x1
        let xh = (1..=4).filter(|&i| !x(2 * i - 1) && (x(2 * i) || x(2 * i + 1))).count();
        let n1 = (1..=4).filter(|&k| x(2 * k - 1) || x(2 * k)).count();
        let n2 = (1..=4).filter(|&k| x(2 * k) || x(2 * k + 1)).count();
        let g12 = xh == 1 && (2..=3).contains(&n1.min(n2));
        t[0][n] = g12 && !((x(2) || x(3) || !x(8)) && x(1));
        t[1][n] = g12 && !((x(6) || x(7) || !x(4)) && x(5));
    }
    t
}

fn pattern(m: &BinaryMap, x: usize, y: usize) -> usize {
    let mut n = 0;
    for (k, (dx, dy)) in OFFSETS.iter().enumerate() {
        let (nx, ny) = (x as isize + dx, y as isize + dy);
        if nx >= 0 && ny >= 0 && (nx as usize) < m.width && (ny as usize) < m.height && m.get(nx as usize, ny as usize)
        {
            n |= 1 << k;
        }
    }
    n
}

/// Thins `m` in place to one-pixel-wide strokes.
pub fn thin(m: &mut BinaryMap) {
    let t = tables();
    let mut delete = Vec::new();
    loop {
        let mut changed = false;
        for table in &t {
            delete.clear();
            for y in 0..m.height {
                for x in 0..m.width {
                    if m.get(x, y) && table[pattern(m, x, y)] {
                        delete.push(y * m.width + x);
                    }
                }
            }
            changed |= !delete.is_empty();
            for &i in &delete {
                m.data[i] = false;
            }
        }
        if !changed {
            return;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn map(rows: &[&str]) -> BinaryMap {
        let w = rows[0].len();
        BinaryMap {
            width: w,
            height: rows.len(),
            data: rows.iter().flat_map(|r| r.bytes().map(|b| b == b'#')).collect(),
        }
    }

    fn show(m: &BinaryMap) -> Vec<String> {
        (0..m.height).map(|y| (0..m.width).map(|x| if m.get(x, y) { '#' } else { '.' }).collect()).collect()
    }

    #[test]
    fn thick_bar_becomes_a_line() {
        let mut m = map(&["..........", ".########.", ".########.", ".########.", ".........."]);
        thin(&mut m);
        let rows = show(&m);
        // Every column of the bar keeps exactly one pixel and the stroke is in the middle row.
        assert_eq!(
            rows[2].matches('#').count() + rows[1].matches('#').count() + rows[3].matches('#').count(),
            m.count()
        );
        assert!(m.count() >= 6 && m.count() <= 8, "{rows:?}");
        assert!(rows[2].contains("######"), "{rows:?}");
    }

    #[test]
    fn one_pixel_lines_and_isolated_pixels_stay() {
        let rows = ["#.........", ".#....###.", "..#.......", "...#....#.", ".........."];
        let mut m = map(&rows);
        thin(&mut m);
        assert_eq!(show(&m), rows.iter().map(|s| s.to_string()).collect::<Vec<_>>());
    }

    #[test]
    fn thinning_is_idempotent_and_never_adds() {
        let mut rng = ravs_tests::Rng(12345);
        for _ in 0..20 {
            let mut m = BinaryMap::new(24, 17);
            for v in m.data.iter_mut() {
                *v = rng.below(3) != 0;
            }
            let before = m.clone();
            thin(&mut m);
            assert!(m.data.iter().zip(&before.data).all(|(&a, &b)| !a || b));
            let once = m.clone();
            thin(&mut m);
            assert_eq!(m, once);
        }
    }
}
