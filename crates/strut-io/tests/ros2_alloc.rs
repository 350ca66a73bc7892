//! A length field of a CDR message cannot make the decoder allocate beyond the message: the
//! largest single allocation while decoding crafted messages is measured with a recording
//! global allocator (this test crate alone needs `unsafe`).
#![allow(unsafe_code)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use strut_io::ros2::msgs::{Float64MultiArray, Imu, JointState, decode, decode_imu};

struct Largest;

static LARGEST: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Largest {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        LARGEST.fetch_max(layout.size(), Ordering::SeqCst);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        LARGEST.fetch_max(new_size, Ordering::SeqCst);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Largest = Largest;

/// Serde's cautious pre-allocation of a sequence: 1 MiB at most.
const BOUND: usize = 1 << 20;

/// A little-endian CDR message: encapsulation header, then `body`.
fn cdr_le(body: &[u8]) -> Vec<u8> {
    let mut v = vec![0u8, 1, 0, 0];
    v.extend_from_slice(body);
    v
}

fn header(frame_len: u32, frame: &[u8]) -> Vec<u8> {
    let mut b = Vec::new();
    b.extend_from_slice(&5i32.to_le_bytes()); // sec
    b.extend_from_slice(&7u32.to_le_bytes()); // nanosec
    b.extend_from_slice(&frame_len.to_le_bytes());
    b.extend_from_slice(frame);
    b
}

#[test]
fn length_fields_do_not_allocate_without_bound() {
    // Warm up whatever the test harness allocates first.
    let _ = decode::<Imu>(&cdr_le(&header(1, b"\0")));
    let cases: Vec<(&str, Vec<u8>)> = vec![
        // Header.frame_id claims 4 GiB.
        ("imu frame_id", cdr_le(&header(0xFFFF_FFF0, b"imu"))),
        // JointState.name claims 2^32 - 1 strings.
        ("joint names", {
            let mut b = header(1, b"\0");
            b.extend_from_slice(&[0, 0, 0, 0][..4 - b.len() % 4 % 4]);
            b.extend_from_slice(&u32::MAX.to_le_bytes());
            cdr_le(&b)
        }),
        // One name claiming 4 GiB.
        ("joint name", {
            let mut b = header(1, b"\0");
            b.extend_from_slice(&[0, 0, 0]);
            b.extend_from_slice(&1u32.to_le_bytes());
            b.extend_from_slice(&0xFFFF_FFF0u32.to_le_bytes());
            b.extend_from_slice(b"strut1");
            cdr_le(&b)
        }),
        // Float64MultiArray.data claims 2^32 - 1 doubles.
        ("array data", {
            let mut b = Vec::new();
            b.extend_from_slice(&0u32.to_le_bytes()); // no dims
            b.extend_from_slice(&0u32.to_le_bytes()); // data_offset
            b.extend_from_slice(&u32::MAX.to_le_bytes());
            b.extend_from_slice(&1.5f64.to_le_bytes());
            cdr_le(&b)
        }),
    ];
    for (name, msg) in cases {
        LARGEST.store(0, Ordering::SeqCst);
        let ok = match name {
            "imu frame_id" => decode::<Imu>(&msg).is_ok(),
            "array data" => decode::<Float64MultiArray>(&msg).is_ok(),
            _ => decode::<JointState>(&msg).is_ok(),
        };
        let largest = LARGEST.load(Ordering::SeqCst);
        assert!(
            !ok,
            "{name}: a message shorter than its length fields decoded"
        );
        assert!(
            largest <= BOUND,
            "{name}: the decoder allocated {largest} bytes at once for a {}-byte message",
            msg.len()
        );
    }
    // The reader's Imu decoder (one test: the allocator's record is shared): a frame_id that
    // claims 4 GiB is an error that allocates only its message; a whole Imu (frame "imu", then
    // 37 float64, 8-aligned) decodes without allocating at all.
    LARGEST.store(0, Ordering::SeqCst);
    assert!(decode_imu(&cdr_le(&header(0xFFFF_FFF0, b"imu"))).is_err());
    assert!(LARGEST.load(Ordering::SeqCst) <= 1024);
    let mut imu = header(4, b"imu\0");
    for i in 0..37u32 {
        imu.extend_from_slice(&f64::from(i).to_le_bytes());
    }
    let imu = cdr_le(&imu);
    LARGEST.store(0, Ordering::SeqCst);
    let a = decode_imu(&imu).unwrap().linear_acceleration;
    assert_eq!(LARGEST.load(Ordering::SeqCst), 0, "decode_imu allocated");
    assert_eq!((a.x, a.y, a.z), (25.0, 26.0, 27.0));
}
