//! An evaluation with a warmed-up scratch does not allocate: a counting global allocator
//! around the second and later evaluations of the door rule file (its own test binary, so no
//! other test allocates meanwhile).

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

// SAFETY: forwards to the system allocator unchanged, only counting calls.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: the caller's contract is passed on to `System`.
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` came from `System.alloc` above with this layout.
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: the caller's contract is passed on to `System`.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn evaluation_does_not_allocate() {
    let engine = sightline_fuzzy::door_rules().unwrap();
    let mut scratch = engine.scratch();
    let vectors = [[0.25, 1.05, 0.45, 0.155], [0.14, 0.95, 0.95, 0.089], [1.0, 1.55, 0.97, 0.16], [0.5, 0.3, 0.2, 0.4]];
    for v in &vectors {
        engine.evaluate(v, &mut scratch).unwrap();
    }
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    let mut sum = 0.0;
    for _ in 0..10 {
        for v in &vectors {
            sum += engine.evaluate(v, &mut scratch).unwrap().iter().sum::<f64>();
        }
    }
    let after = ALLOCATIONS.load(Ordering::Relaxed);
    assert!(sum > 0.0);
    assert_eq!(after - before, 0, "allocations during 40 evaluations");
}
