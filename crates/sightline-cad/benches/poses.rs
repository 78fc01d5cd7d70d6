//! Stable poses of a part the size of the belt cell's shaver mesh: an elliptic tube of 64 rings ×
//! 36 vertices (2306 vertices, 4608 triangles) capped by fans, read as a `Mesh`.

use criterion::{Criterion, criterion_group, criterion_main};
use sightline_cad::{ClassOptions, ConvexHull, Mesh, stable_poses};
use sightline_geometry::Point3;
use std::f64::consts::TAU;

fn tube() -> Mesh {
    let (rings, around) = (64u32, 36u32);
    let mut vertices = Vec::new();
    for i in 0..rings {
        let x = 125.0 * i as f64 / (rings - 1) as f64;
        for j in 0..around {
            let phi = TAU * j as f64 / around as f64;
            let back = if phi.sin() >= 0.0 { 6.5 } else { 4.5 };
            vertices.push(Point3::new(x, 8.5 * phi.cos(), back * phi.sin()));
        }
    }
    let (tail, head) = (vertices.len() as u32, vertices.len() as u32 + 1);
    vertices.push(Point3::new(0.0, 0.0, 0.0));
    vertices.push(Point3::new(125.0, 0.0, 0.0));
    let idx = |i: u32, j: u32| i * around + j % around;
    let mut triangles = Vec::new();
    for i in 0..rings - 1 {
        for j in 0..around {
            triangles.push([idx(i, j), idx(i, j + 1), idx(i + 1, j)]);
            triangles.push([idx(i, j + 1), idx(i + 1, j + 1), idx(i + 1, j)]);
        }
    }
    for j in 0..around {
        triangles.push([tail, idx(0, j + 1), idx(0, j)]);
        triangles.push([head, idx(rings - 1, j), idx(rings - 1, j + 1)]);
    }
    Mesh::new("tube", vertices, triangles).unwrap()
}

fn bench(c: &mut Criterion) {
    let mesh = tube();
    let poi = Some(Point3::new(42.5, 0.0, 0.0));
    let options = ClassOptions { rocking_deg: 10.0, ..Default::default() };
    c.bench_function("convex_hull_tube_2306", |b| {
        b.iter(|| ConvexHull::new("tube", mesh.vertices().to_vec()).unwrap())
    });
    c.bench_function("stable_poses_tube_2306", |b| b.iter(|| stable_poses(&mesh, poi, &options).unwrap()));
}

criterion_group!(benches, bench);
criterion_main!(benches);
