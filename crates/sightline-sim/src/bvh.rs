//! Axis-aligned bounding boxes and a binary bounding-volume hierarchy (binned SAH build), used
//! both over a scene's objects and over a mesh's triangles.

use sightline_geometry::{Point3, Vector3};

/// An axis-aligned box.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Aabb {
    pub min: [f64; 3],
    pub max: [f64; 3],
}

impl Aabb {
    pub const EMPTY: Self = Self { min: [f64::INFINITY; 3], max: [f64::NEG_INFINITY; 3] };

    pub fn from_points<'a>(points: impl IntoIterator<Item = &'a Point3>) -> Self {
        let mut b = Self::EMPTY;
        for p in points {
            b.grow_point(p);
        }
        b
    }

    pub fn grow_point(&mut self, p: &Point3) {
        for k in 0..3 {
            self.min[k] = self.min[k].min(p[k]);
            self.max[k] = self.max[k].max(p[k]);
        }
    }

    pub fn grow(&mut self, other: &Aabb) {
        for k in 0..3 {
            self.min[k] = self.min[k].min(other.min[k]);
            self.max[k] = self.max[k].max(other.max[k]);
        }
    }

    pub fn centre(&self, axis: usize) -> f64 {
        0.5 * (self.min[axis] + self.max[axis])
    }

    pub fn area(&self) -> f64 {
        let d = [self.max[0] - self.min[0], self.max[1] - self.min[1], self.max[2] - self.min[2]];
        if d.iter().any(|v| *v < 0.0) {
            return 0.0;
        }
        2.0 * (d[0] * d[1] + d[1] * d[2] + d[2] * d[0])
    }

    /// The 8 corners.
    pub fn corners(&self) -> [Point3; 8] {
        let mut out = [Point3::origin(); 8];
        for (i, c) in out.iter_mut().enumerate() {
            *c = Point3::new(
                if i & 1 == 0 { self.min[0] } else { self.max[0] },
                if i & 2 == 0 { self.min[1] } else { self.max[1] },
                if i & 4 == 0 { self.min[2] } else { self.max[2] },
            );
        }
        out
    }

    /// Slab test: entry distance when the ray meets the box within (0, t_max).
    #[inline]
    pub fn hit(&self, ray: &RayInv, t_max: f64) -> Option<f64> {
        let mut t0 = 0.0f64;
        let mut t1 = t_max;
        for k in 0..3 {
            let a = (self.min[k] - ray.origin[k]) * ray.inv[k];
            let b = (self.max[k] - ray.origin[k]) * ray.inv[k];
            let (near, far) = if a < b { (a, b) } else { (b, a) };
            // NaN (0 · ∞ when the origin lies on a slab plane) keeps the previous bound.
            if near > t0 {
                t0 = near;
            }
            if far < t1 {
                t1 = far;
            }
            if t0 > t1 {
                return None;
            }
        }
        Some(t0)
    }
}

/// A ray with its reciprocal direction precomputed for slab tests.
#[derive(Debug, Clone, Copy)]
pub(crate) struct RayInv {
    pub origin: [f64; 3],
    pub inv: [f64; 3],
}

impl RayInv {
    pub fn new(origin: &Point3, dir: &Vector3) -> Self {
        Self { origin: [origin.x, origin.y, origin.z], inv: [1.0 / dir.x, 1.0 / dir.y, 1.0 / dir.z] }
    }
}

#[derive(Debug, Clone, Copy)]
struct Node {
    bounds: Aabb,
    /// Leaf: first index into `order`; inner: index of the left child (right = left + 1).
    first: u32,
    /// Leaf: number of primitives (> 0); inner: 0.
    count: u32,
}

/// A BVH over primitives given by their boxes; primitives are referred to by their index.
#[derive(Debug, Clone, Default)]
pub(crate) struct Bvh {
    nodes: Vec<Node>,
    order: Vec<u32>,
}

const LEAF_SIZE: usize = 2;
const BINS: usize = 12;

impl Bvh {
    pub fn build(boxes: &[Aabb]) -> Self {
        let mut bvh = Self { nodes: Vec::new(), order: (0..boxes.len() as u32).collect() };
        if boxes.is_empty() {
            return bvh;
        }
        bvh.nodes.reserve(2 * boxes.len());
        bvh.nodes.push(Node { bounds: Aabb::EMPTY, first: 0, count: 0 });
        bvh.split(0, 0, boxes.len(), boxes);
        bvh
    }

    fn split(&mut self, node: usize, start: usize, end: usize, boxes: &[Aabb]) {
        let mut bounds = Aabb::EMPTY;
        let mut centres = Aabb::EMPTY;
        for &i in &self.order[start..end] {
            let b = &boxes[i as usize];
            bounds.grow(b);
            centres.grow_point(&Point3::new(b.centre(0), b.centre(1), b.centre(2)));
        }
        self.nodes[node].bounds = bounds;
        let n = end - start;
        if n <= LEAF_SIZE {
            self.nodes[node].first = start as u32;
            self.nodes[node].count = n as u32;
            return;
        }
        // Binned surface-area heuristic on the widest centre axis.
        let extent = [0, 1, 2].map(|k| centres.max[k] - centres.min[k]);
        let axis = if extent[0] >= extent[1] && extent[0] >= extent[2] {
            0
        } else if extent[1] >= extent[2] {
            1
        } else {
            2
        };
        let mut mid = start + n / 2;
        if extent[axis] > 0.0 {
            let scale = BINS as f64 / extent[axis];
            let bin_of = |b: &Aabb| (((b.centre(axis) - centres.min[axis]) * scale) as usize).min(BINS - 1);
            let mut bin_box = [Aabb::EMPTY; BINS];
            let mut bin_count = [0usize; BINS];
            for &i in &self.order[start..end] {
                let k = bin_of(&boxes[i as usize]);
                bin_box[k].grow(&boxes[i as usize]);
                bin_count[k] += 1;
            }
            let mut best = (f64::INFINITY, 0usize);
            for cut in 1..BINS {
                let (mut left, mut right) = (Aabb::EMPTY, Aabb::EMPTY);
                let (mut nl, mut nr) = (0, 0);
                for k in 0..cut {
                    left.grow(&bin_box[k]);
                    nl += bin_count[k];
                }
                for k in cut..BINS {
                    right.grow(&bin_box[k]);
                    nr += bin_count[k];
                }
                if nl == 0 || nr == 0 {
                    continue;
                }
                let cost = left.area() * nl as f64 + right.area() * nr as f64;
                if cost < best.0 {
                    best = (cost, cut);
                }
            }
            if best.0.is_finite() {
                let slice = &mut self.order[start..end];
                let mut i = 0;
                let mut j = slice.len();
                while i < j {
                    if bin_of(&boxes[slice[i] as usize]) < best.1 {
                        i += 1;
                    } else {
                        j -= 1;
                        slice.swap(i, j);
                    }
                }
                mid = start + i;
            }
        }
        if mid == start || mid == end {
            mid = start + n / 2;
            self.order[start..end]
                .sort_by(|a, b| boxes[*a as usize].centre(axis).total_cmp(&boxes[*b as usize].centre(axis)));
        }
        let left = self.nodes.len();
        self.nodes.push(Node { bounds: Aabb::EMPTY, first: 0, count: 0 });
        self.nodes.push(Node { bounds: Aabb::EMPTY, first: 0, count: 0 });
        self.nodes[node].first = left as u32;
        self.nodes[node].count = 0;
        self.split(left, start, mid, boxes);
        self.split(left + 1, mid, end, boxes);
    }

    /// Closest hit: `test(prim, t_max)` returns the distance of a hit closer than `t_max`.
    /// Returns the primitive and its distance.
    #[inline]
    pub fn closest<F>(&self, ray: &RayInv, mut t_max: f64, mut test: F) -> Option<(u32, f64)>
    where
        F: FnMut(u32, f64) -> Option<f64>,
    {
        let root = self.nodes.first()?;
        let t_root = root.bounds.hit(ray, t_max)?;
        let mut best = None;
        // (node, entry distance): a node is skipped when a closer hit was found after its push.
        let mut stack = Stack::new((0u32, 0.0f64));
        stack.push((0, t_root));
        while let Some((index, t_entry)) = stack.pop() {
            if t_entry > t_max {
                continue;
            }
            let node = &self.nodes[index as usize];
            if node.count > 0 {
                for &prim in &self.order[node.first as usize..(node.first + node.count) as usize] {
                    if let Some(t) = test(prim, t_max)
                        && t < t_max
                    {
                        t_max = t;
                        best = Some((prim, t));
                    }
                }
                continue;
            }
            let (l, r) = (node.first, node.first + 1);
            let hl = self.nodes[l as usize].bounds.hit(ray, t_max);
            let hr = self.nodes[r as usize].bounds.hit(ray, t_max);
            // Push the far child first so the near one is visited next.
            match (hl, hr) {
                (Some(a), Some(b)) if a <= b => {
                    stack.push((r, b));
                    stack.push((l, a));
                }
                (Some(a), Some(b)) => {
                    stack.push((l, a));
                    stack.push((r, b));
                }
                (Some(a), None) => stack.push((l, a)),
                (None, Some(b)) => stack.push((r, b)),
                (None, None) => {}
            }
        }
        best
    }

    /// Any hit closer than `t_max`.
    #[inline]
    pub fn any<F>(&self, ray: &RayInv, t_max: f64, mut test: F) -> bool
    where
        F: FnMut(u32, f64) -> bool,
    {
        if self.nodes.is_empty() {
            return false;
        }
        let mut stack = Stack::new(0u32);
        stack.push(0);
        while let Some(index) = stack.pop() {
            let node = &self.nodes[index as usize];
            if node.bounds.hit(ray, t_max).is_none() {
                continue;
            }
            if node.count > 0 {
                for &prim in &self.order[node.first as usize..(node.first + node.count) as usize] {
                    if test(prim, t_max) {
                        return true;
                    }
                }
            } else {
                stack.push(node.first);
                stack.push(node.first + 1);
            }
        }
        false
    }
}

/// Traversal stack: a small array on the stack (cheap to set up once per ray, which matters at
/// millions of rays per frame) that spills into a `Vec` for unusually deep trees, so no node is
/// ever dropped.
struct Stack<T: Copy> {
    inline: [T; STACK_INLINE],
    top: usize,
    spill: Vec<T>,
}

const STACK_INLINE: usize = 24;

impl<T: Copy> Stack<T> {
    #[inline]
    fn new(fill: T) -> Self {
        Self { inline: [fill; STACK_INLINE], top: 0, spill: Vec::new() }
    }

    #[inline]
    fn push(&mut self, value: T) {
        if self.top < STACK_INLINE {
            self.inline[self.top] = value;
            self.top += 1;
        } else {
            self.spill.push(value);
        }
    }

    /// The most recently pushed value (spilled values are always the most recent ones).
    #[inline]
    fn pop(&mut self) -> Option<T> {
        if let Some(v) = self.spill.pop() {
            return Some(v);
        }
        if self.top == 0 {
            return None;
        }
        self.top -= 1;
        Some(self.inline[self.top])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn closest_matches_brute_force() {
        // Unit boxes along x; a ray along +x from the left hits the first.
        let boxes: Vec<Aabb> = (0..50)
            .map(|i| Aabb { min: [i as f64 * 2.0, -0.5, -0.5], max: [i as f64 * 2.0 + 1.0, 0.5, 0.5] })
            .collect();
        let bvh = Bvh::build(&boxes);
        let ray = RayInv::new(&Point3::new(-10.0, 0.1, 0.2), &Vector3::new(1.0, 0.0, 0.0));
        let hit = bvh.closest(&ray, f64::INFINITY, |p, tmax| boxes[p as usize].hit(&ray, tmax).filter(|t| *t < tmax));
        assert_eq!(hit.map(|h| h.0), Some(0));
        let ray_back = RayInv::new(&Point3::new(200.0, 0.1, 0.2), &Vector3::new(-1.0, 0.0, 0.0));
        let hit = bvh
            .closest(&ray_back, f64::INFINITY, |p, tmax| boxes[p as usize].hit(&ray_back, tmax).filter(|t| *t < tmax));
        assert_eq!(hit.map(|h| h.0), Some(49));
        assert!(bvh.any(&ray_back, f64::INFINITY, |p, tmax| boxes[p as usize].hit(&ray_back, tmax).is_some()));
    }

    #[test]
    fn deep_trees_lose_no_nodes() {
        // Geometrically spaced boxes make a lopsided tree deeper than the inline stack; every
        // closest hit must still match brute force.
        let boxes: Vec<Aabb> = (0..120)
            .map(|i| {
                let x = 1.15f64.powi(i);
                Aabb { min: [x, -0.5, -0.5 + 0.001 * i as f64], max: [x * 1.05, 0.5, 0.5] }
            })
            .collect();
        let bvh = Bvh::build(&boxes);
        for k in 0..50 {
            let y = -0.45 + 0.018 * k as f64;
            let origin = Point3::new(1e9, y, 0.0);
            let ray = RayInv::new(&origin, &Vector3::new(-1.0, 0.0, 0.0));
            let brute = (0..boxes.len())
                .filter_map(|i| boxes[i].hit(&ray, f64::INFINITY).map(|t| (i as u32, t)))
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .map(|h| h.0);
            let hit = bvh.closest(&ray, f64::INFINITY, |p, tmax| boxes[p as usize].hit(&ray, tmax));
            assert_eq!(hit.map(|h| h.0), brute);
        }
    }
}
