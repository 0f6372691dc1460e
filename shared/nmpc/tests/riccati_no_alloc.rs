//! The Riccati backend does not allocate inside `solve`, cold or warm-started: a counting
//! global allocator sees no allocation while it solves paper-sized QPs (after construction).

mod random_qp;

use hexa_nmpc::ocp_qp::{OcpQpSolution, QpBackend};
use hexa_nmpc::{QpSettings, RiccatiBackend};
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

struct Counting;

static COUNTING: AtomicBool = AtomicBool::new(false);
static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

// SAFETY: forwards every call to the system allocator unchanged; only counts.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if COUNTING.load(Ordering::Relaxed) {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if COUNTING.load(Ordering::Relaxed) {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn solve_does_not_allocate() {
    let model = random_qp::model();
    let instances: Vec<_> = (0..6)
        .map(|i| random_qp::instance(&model, 20, 4, 3, 300 + i))
        .collect();
    let mut backend = RiccatiBackend::new(&instances[0].dims, &QpSettings::default());
    let mut out = OcpQpSolution::new(&instances[0].dims);
    COUNTING.store(true, Ordering::Relaxed);
    let mut solved = 0;
    for qp in &instances {
        // Cold, then the same QP again (warm-started from its own solution).
        for _ in 0..2 {
            solved += u32::from(backend.solve(qp, &mut out).is_ok());
        }
    }
    COUNTING.store(false, Ordering::Relaxed);
    assert_eq!(solved, 12);
    assert_eq!(ALLOCATIONS.load(Ordering::Relaxed), 0);
}
