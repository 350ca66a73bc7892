//! The counting global allocator of the allocation tests (`bank_alloc`, `kalman_alloc`: each
//! is a test binary of its own, because a global allocator is one per binary). Only the
//! thread that called [`start_counting`] counts, until [`stop_counting`].

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

pub struct Counting;

static ALLOCS: AtomicUsize = AtomicUsize::new(0);

std::thread_local! {
    /// Whether this thread's allocations count: only the test's own thread, while it steps.
    /// A process-wide count also saw the test harness's (its "has been running for over 60
    /// seconds" notice on a loaded machine: 4 allocations, a failure in 1 of 4 runs there).
    static COUNTING: Cell<bool> = const { Cell::new(false) };
}

fn count() {
    if COUNTING.try_with(Cell::get).unwrap_or(false) {
        ALLOCS.fetch_add(1, Ordering::SeqCst);
    }
}

/// Counts this thread's allocations from now on.
pub fn start_counting() -> usize {
    COUNTING.with(|c| c.set(true));
    ALLOCS.load(Ordering::SeqCst)
}

/// Stops counting; the allocations counted since `start_counting`'s value.
pub fn stop_counting(before: usize) -> usize {
    COUNTING.with(|c| c.set(false));
    ALLOCS.load(Ordering::SeqCst) - before
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;
