//! Distance-2 colouring of a mesh: no two vertices of one colour within two edges of
//! each other. A displacement of v changes only terms (springs, dihedrals) among v, its
//! ring and the ring's far vertices, and reads nothing else, so two vertices at distance
//! three or more share no energy term and neither reads what the other writes: the
//! vertices of one colour can be moved at the same time, exactly.
//!
//! The lower bound is 7 (a six-fold vertex and its ring are mutually within two
//! edges); the flat triangular lattice reaches it with colour (a + 3 b) mod 7. The
//! twelve disclinations break that pattern, so the colouring is found by search:
//! greedy in storage order, Culberson's iterated greedy (recolour class by class,
//! never more colours), then repeatedly a min-conflicts tabu search for one colour
//! fewer, started from the best colouring with its smallest class dissolved. Every
//! choice is drawn from a fixed-seed stream and every budget is a count of steps, so
//! the result is a function of the mesh alone.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::Mesh;

/// Most colours a colouring may use (a sweep has one phase per colour; the hot loop
/// indexes a class by a u8).
pub const MAX_COLOURS: usize = 255;

/// Culberson iterated-greedy passes after the first greedy colouring.
const GREEDY_PASSES: usize = 30;
/// ... stopping after this many passes in a row without a colour fewer.
const STALE_PASSES: usize = 6;
/// Local-search steps allowed for each attempt at one colour fewer, per vertex.
const STEPS_PER_VERTEX: usize = 4;
const STEPS_MIN: usize = 50_000;

/// A distance-2 colouring and its classes (each class's vertices in increasing order).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Colouring {
    /// The colour of every vertex, 0..n_colours.
    pub colour: Vec<u8>,
    class_offsets: Vec<u32>,
    class_members: Vec<u32>,
}

impl Colouring {
    /// The classes of a colour vector (colours must be 0..k, each used).
    pub fn from_colours(colour: Vec<u8>) -> Colouring {
        let k = colour.iter().map(|&c| c as usize + 1).max().unwrap_or(0);
        let mut count = vec![0u32; k + 1];
        for &c in &colour {
            count[c as usize + 1] += 1;
        }
        for c in 0..k {
            count[c + 1] += count[c];
        }
        let mut fill = count.clone();
        let mut members = vec![0u32; colour.len()];
        for (v, &c) in colour.iter().enumerate() {
            members[fill[c as usize] as usize] = v as u32;
            fill[c as usize] += 1;
        }
        Colouring {
            colour,
            class_offsets: count,
            class_members: members,
        }
    }

    pub fn n_colours(&self) -> usize {
        self.class_offsets.len() - 1
    }

    /// The vertices of colour c, in increasing order.
    #[inline]
    pub fn class(&self, c: usize) -> &[u32] {
        &self.class_members[self.class_offsets[c] as usize..self.class_offsets[c + 1] as usize]
    }

    /// Size of the smallest and the largest class.
    pub fn class_size_range(&self) -> (usize, usize) {
        let sizes = (0..self.n_colours()).map(|c| self.class(c).len());
        (sizes.clone().min().unwrap_or(0), sizes.max().unwrap_or(0))
    }

    pub fn heap_bytes(&self) -> usize {
        self.colour.capacity() + 4 * (self.class_offsets.capacity() + self.class_members.capacity())
    }

    /// The first pair of vertices of one colour within two edges of each other, if any
    /// (checked exhaustively: every vertex against its whole 2-neighbourhood).
    pub fn conflict(&self, mesh: &Mesh) -> Option<(u32, u32)> {
        let balls = Balls::new(mesh);
        (0..mesh.n_vertices()).find_map(|v| {
            balls
                .of(v)
                .iter()
                .find(|&&u| self.colour[u as usize] == self.colour[v])
                .map(|&u| (v as u32, u))
        })
    }
}

/// Every vertex's distance-1 and distance-2 neighbours (itself excluded), sorted, as
/// compressed rows.
pub(crate) struct Balls {
    offsets: Vec<u32>,
    items: Vec<u32>,
}

impl Balls {
    pub fn new(mesh: &Mesh) -> Balls {
        let n = mesh.n_vertices();
        let mut offsets = Vec::with_capacity(n + 1);
        let mut items = Vec::with_capacity(19 * n);
        offsets.push(0u32);
        let mut ball: Vec<u32> = Vec::with_capacity(1 + 8 * 9);
        for v in 0..n {
            ball.clear();
            for &a in mesh.ring(v) {
                ball.push(a);
                ball.extend_from_slice(mesh.ring(a as usize));
            }
            ball.sort_unstable();
            ball.dedup();
            items.extend(ball.iter().copied().filter(|&u| u as usize != v));
            offsets.push(items.len() as u32);
        }
        Balls { offsets, items }
    }

    #[inline]
    pub fn of(&self, v: usize) -> &[u32] {
        &self.items[self.offsets[v] as usize..self.offsets[v + 1] as usize]
    }
}

/// The distance-2 colouring of a mesh (see the module notes): deterministic, a function
/// of the topology alone.
pub fn distance2_colouring(mesh: &Mesh) -> Colouring {
    let n = mesh.n_vertices();
    let balls = Balls::new(mesh);
    let order: Vec<u32> = (0..n as u32).collect();
    let mut colour = greedy(&balls, &order, n);
    let mut k = n_used(&colour);
    // Culberson: recolouring the classes one after another in any order never needs
    // more colours; largest classes first tends to merge the small ones away.
    let mut order = order;
    let mut stale = 0;
    for pass in 0..GREEDY_PASSES {
        let mut size = [0usize; 256];
        for &c in &colour {
            size[c as usize] += 1;
        }
        let mut classes: Vec<(usize, u8)> = (0..k as u8).map(|c| (size[c as usize], c)).collect();
        if pass % 2 == 0 {
            classes.sort_by(|a, b| b.cmp(a));
        } else {
            classes.reverse();
        }
        // Vertices grouped by class in the chosen class order (a counting sort).
        let mut start = [0usize; 257];
        for (rank, &(_, c)) in classes.iter().enumerate() {
            start[rank + 1] = start[rank] + size[c as usize];
        }
        let mut rank_of = [0usize; 256];
        for (rank, &(_, c)) in classes.iter().enumerate() {
            rank_of[c as usize] = rank;
        }
        order.clear();
        order.resize(n, 0);
        for v in 0..n {
            let r = rank_of[colour[v] as usize];
            order[start[r]] = v as u32;
            start[r] += 1;
        }
        let next = greedy(&balls, &order, n);
        let kn = n_used(&next);
        debug_assert!(kn <= k);
        colour = next;
        // Stop once a few passes in a row have not removed a colour.
        stale = if kn < k { 0 } else { stale + 1 };
        k = kn;
        if stale == STALE_PASSES {
            break;
        }
    }
    let mut rng = ChaCha8Rng::seed_from_u64(0x636f_6c6f_7572);
    let budget = STEPS_MIN.max(STEPS_PER_VERTEX * n);
    while k > 7 {
        match fewer_colours(&balls, &colour, k, budget, &mut rng) {
            Some(c) => {
                colour = c;
                k -= 1;
            }
            None => break,
        }
    }
    Colouring::from_colours(canonical(&colour, k))
}

/// Greedy: each vertex in `order` takes the smallest colour none of its
/// 2-neighbourhood has.
fn greedy(balls: &Balls, order: &[u32], n: usize) -> Vec<u8> {
    const NONE: u8 = u8::MAX;
    let mut colour = vec![NONE; n];
    for &v in order {
        let mut used = [false; 256];
        for &u in balls.of(v as usize) {
            let c = colour[u as usize];
            if c != NONE {
                used[c as usize] = true;
            }
        }
        let c = used.iter().position(|&u| !u).expect("at most 255 colours");
        assert!(
            c < MAX_COLOURS,
            "a distance-2 colouring needs more than 255 colours"
        );
        colour[v as usize] = c as u8;
    }
    colour
}

fn n_used(colour: &[u8]) -> usize {
    colour.iter().map(|&c| c as usize + 1).max().unwrap_or(0)
}

/// Colours renumbered by class size, largest first (ties: the smaller first vertex), so
/// the labels do not depend on how the search found them.
fn canonical(colour: &[u8], k: usize) -> Vec<u8> {
    let mut info: Vec<(usize, usize, u8)> = (0..k as u8)
        .map(|c| {
            let size = colour.iter().filter(|&&x| x == c).count();
            let first = colour.iter().position(|&x| x == c).unwrap_or(usize::MAX);
            (size, first, c)
        })
        .collect();
    info.sort_by(|a, b| b.0.cmp(&a.0).then(a.1.cmp(&b.1)));
    let mut relabel = [0u8; 256];
    for (new, &(_, _, old)) in info.iter().enumerate() {
        relabel[old as usize] = new as u8;
    }
    colour.iter().map(|&c| relabel[c as usize]).collect()
}

/// A (k - 1)-colouring found by min-conflicts tabu search from the k-colouring
/// `colour` with its smallest class spread over the others, or None within `budget`
/// steps.
fn fewer_colours(
    balls: &Balls,
    colour: &[u8],
    k: usize,
    budget: usize,
    rng: &mut ChaCha8Rng,
) -> Option<Vec<u8>> {
    let n = colour.len();
    let m = k - 1;
    let sizes: Vec<usize> = (0..k as u8)
        .map(|c| colour.iter().filter(|&&x| x == c).count())
        .collect();
    let drop = (0..k).min_by_key(|&c| (sizes[c], c)).unwrap() as u8;
    // Colours 0..m: the dropped colour's label goes to the last one.
    let mut c: Vec<u8> = colour
        .iter()
        .map(|&x| if x == (m as u8) { drop } else { x })
        .collect();
    let dissolved: Vec<usize> = (0..n).filter(|&v| colour[v] == drop).collect();
    // gamma[v * m + col]: neighbours of v (within two edges) with colour col.
    let mut gamma = vec![0u16; n * m];
    const UNSET: u8 = u8::MAX;
    for &v in &dissolved {
        c[v] = UNSET;
    }
    for v in 0..n {
        if c[v] == UNSET {
            continue;
        }
        for &u in balls.of(v) {
            gamma[u as usize * m + c[v] as usize] += 1;
        }
    }
    for &v in &dissolved {
        let g = &gamma[v * m..(v + 1) * m];
        let best = (0..m).min_by_key(|&col| (g[col], col)).unwrap();
        c[v] = best as u8;
        for &u in balls.of(v) {
            gamma[u as usize * m + best] += 1;
        }
    }
    // The conflicted vertices, as a list with positions for O(1) removal.
    const OUT: u32 = u32::MAX;
    let mut pos = vec![OUT; n];
    let mut list: Vec<u32> = Vec::new();
    let conflicted = |v: usize, c: &[u8], gamma: &[u16]| gamma[v * m + c[v] as usize] > 0;
    for (v, p) in pos.iter_mut().enumerate() {
        if conflicted(v, &c, &gamma) {
            *p = list.len() as u32;
            list.push(v as u32);
        }
    }
    let mut tabu = vec![0u32; n * m];
    for step in 1..=budget as u32 {
        if list.is_empty() {
            return Some(c);
        }
        let v = list[rng.random_range(0..list.len())] as usize;
        let old = c[v] as usize;
        let g = &gamma[v * m..(v + 1) * m];
        // The least conflicted colour that is not tabu (a colour free of conflicts is
        // taken even when tabu); ties broken from a random start.
        let start = rng.random_range(0..m);
        let mut best = usize::MAX;
        let mut best_g = u16::MAX;
        for i in 0..m {
            let col = (start + i) % m;
            if col == old {
                continue;
            }
            let allowed = tabu[v * m + col] < step || g[col] == 0;
            if allowed && g[col] < best_g {
                best = col;
                best_g = g[col];
            }
        }
        if best == usize::MAX {
            continue;
        }
        c[v] = best as u8;
        tabu[v * m + old] = step + 7 + rng.random_range(0..10u32);
        for &u in balls.of(v) {
            let u = u as usize;
            gamma[u * m + old] -= 1;
            gamma[u * m + best] += 1;
            let now = conflicted(u, &c, &gamma);
            let was = pos[u] != OUT;
            if now && !was {
                pos[u] = list.len() as u32;
                list.push(u as u32);
            } else if !now && was {
                remove(&mut list, &mut pos, u);
            }
        }
        let now = conflicted(v, &c, &gamma);
        let was = pos[v] != OUT;
        if now && !was {
            pos[v] = list.len() as u32;
            list.push(v as u32);
        } else if !now && was {
            remove(&mut list, &mut pos, v);
        }
    }
    list.is_empty().then_some(c)
}

fn remove(list: &mut Vec<u32>, pos: &mut [u32], v: usize) {
    let i = pos[v] as usize;
    let last = *list.last().unwrap();
    list[i] = last;
    pos[last as usize] = i as u32;
    list.pop();
    pos[v] = u32::MAX;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn colourings_are_distance_two_deterministic_and_small() {
        for (p, q) in [(3, 0), (4, 1), (7, 4), (6, 6), (12, 3), (10, 0)] {
            let mesh = Mesh::icosadeltahedron(p, q);
            let a = distance2_colouring(&mesh);
            assert_eq!(a.conflict(&mesh), None, "({p},{q})");
            assert!(a.n_colours() <= 12, "({p},{q}): {} colours", a.n_colours());
            assert!(a.n_colours() >= 7);
            let covered: usize = (0..a.n_colours()).map(|c| a.class(c).len()).sum();
            assert_eq!(covered, mesh.n_vertices());
            for c in 0..a.n_colours() {
                assert!(a.class(c).windows(2).all(|w| w[0] < w[1]));
                assert!(a
                    .class(c)
                    .iter()
                    .all(|&v| a.colour[v as usize] as usize == c));
            }
            assert_eq!(a, distance2_colouring(&mesh), "({p},{q}) deterministic");
        }
    }

    #[test]
    fn the_conflict_check_finds_a_planted_conflict() {
        let mesh = Mesh::icosadeltahedron(4, 1);
        let mut c = distance2_colouring(&mesh).colour;
        // Vertex 20 takes the colour of a far vertex of its ring (distance 2).
        let a = mesh.ring(20)[0] as usize;
        let far = *mesh
            .ring(a)
            .iter()
            .find(|&&u| u != 20 && !mesh.ring(20).contains(&u))
            .unwrap();
        c[20] = c[far as usize];
        assert!(Colouring::from_colours(c).conflict(&mesh).is_some());
    }
}

#[cfg(test)]
mod measure {
    use super::*;

    /// The figures docs/model.md quotes: `cargo test --release --lib colour_counts -- --ignored --nocapture`.
    #[test]
    #[ignore]
    fn colour_counts() {
        for (p, q) in [(7, 4), (12, 3), (18, 10), (25, 0), (100, 0), (200, 0)] {
            let mesh = Mesh::icosadeltahedron(p, q);
            let t = std::time::Instant::now();
            let c = distance2_colouring(&mesh);
            let (lo, hi) = c.class_size_range();
            println!(
                "({p},{q}) N = {}: {} colours, classes {lo}..{hi}, {:.2} s",
                mesh.n_vertices(),
                c.n_colours(),
                t.elapsed().as_secs_f64()
            );
        }
    }
}
