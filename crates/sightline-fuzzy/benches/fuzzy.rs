//! One evaluation of a fuzzy system with a reused scratch: the door rule file on four typical
//! parts, and, when `SIGHTLINE_DATA` is set, the oracle's system on its 50 vectors (scikit-fuzzy
//! 0.5: 34.8 ms per evaluation on this machine). Run with
//! `SIGHTLINE_DATA=../shared/data cargo bench -p sightline-fuzzy --bench fuzzy`.
//! Measured (December 2026, 2 shared cores, load 15): door rules 3.3 µs CPU / 14.8 µs wall,
//! oracle system 4.2 µs CPU / 16.5 µs wall per evaluation.

use criterion::{Criterion, criterion_group, criterion_main};
use sightline_fuzzy::{Engine, door_rules};
use std::hint::black_box;
use std::time::Duration;

#[path = "../tests/common/oracle.rs"]
#[allow(dead_code)]
mod oracle;

/// This thread's CPU time. The bench machine is shared (2 cores, often a load of 15), so wall
/// time includes other processes' turns; the `_cpu` benches count only this thread's.
fn thread_cpu_time() -> Duration {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: `ts` is a valid, writable timespec for the duration of the call.
    let status = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    if status != 0 {
        return Duration::ZERO;
    }
    Duration::new(u64::try_from(ts.tv_sec).unwrap_or(0), u32::try_from(ts.tv_nsec).unwrap_or(0))
}

/// Evaluates `vectors` in turn, one per iteration, timed by the wall clock and by this
/// thread's CPU time.
fn bench_vectors(c: &mut Criterion, name: &str, engine: &Engine, vectors: &[Vec<f64>]) {
    let mut scratch = engine.scratch();
    let mut next = vectors.iter().cycle();
    let mut evaluate = move || {
        let inputs = next.next().map_or(&[][..], |v| v.as_slice());
        black_box(engine.evaluate(black_box(inputs), &mut scratch).map(|s| s[0]).ok());
    };
    c.bench_function(name, |b| b.iter(&mut evaluate));
    c.bench_function(&format!("{name}_cpu"), |b| {
        b.iter_custom(|iterations| {
            let start = thread_cpu_time();
            for _ in 0..iterations {
                evaluate();
            }
            thread_cpu_time().saturating_sub(start)
        })
    });
}

fn benches(c: &mut Criterion) {
    if let Ok(door) = door_rules() {
        // position, height, shape, size: a handle, a lock cover, a door plate, a switch.
        let typical =
            [[0.25, 1.05, 0.45, 0.155], [0.14, 0.95, 0.95, 0.089], [1.0, 1.55, 0.97, 0.16], [0.0, 1.05, 0.97, 0.115]];
        bench_vectors(c, "door_rules_evaluate", &door, &typical.map(|v| v.to_vec()));
    }
    let Some(path) = oracle::path() else { return };
    let data = oracle::load(&path);
    let Ok(engine) = Engine::new(oracle::system(&data)) else { return };
    let vectors: Vec<Vec<f64>> = data["vectors"]
        .as_array()
        .into_iter()
        .flatten()
        .map(|case| {
            let mut inputs = vec![0.0; engine.inputs().count()];
            for (name, value) in case["input"].as_object().into_iter().flatten() {
                if let (Some(i), Some(v)) = (engine.input_index(name), value.as_f64()) {
                    inputs[i] = v;
                }
            }
            inputs
        })
        .collect();
    bench_vectors(c, "oracle_system_evaluate", &engine, &vectors);
}

criterion_group!(fuzzy, benches);
criterion_main!(fuzzy);
