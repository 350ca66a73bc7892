//! Dispatch from run-time sizes to the const-generic core: `with_nm!(n, m, |N, M| body,
//! _ => fallback)` expands to one `match` arm per supported `(N, M)` (N = 1…9, M = 1…6), in
//! which `N` and `M` are `const` items usable as const generic arguments; `with_n!` does the
//! same over `N` alone. The fallback arm handles sizes out of range.
//!
//! The arms are generated from the lists of sizes by `with_size!` (one `match` over a list),
//! so the supported sizes are written once each, here, and must match
//! [`MAX_N`](crate::convert::MAX_N) and [`MAX_M`](crate::convert::MAX_M) (a test checks it).

/// One `match` arm per size in the list: `with_size!(v, |K| body, _ => fallback, [1 2 3])`
/// runs `body` with `const K: usize` equal to `v`, or `fallback` for a size not listed.
macro_rules! with_size {
    ($v:expr, |$K:ident| $body:expr, _ => $fallback:expr, [$($k:literal)+]) => {
        match $v {
            $(
                $k => {
                    const $K: usize = $k;
                    $body
                }
            )+
            _ => $fallback,
        }
    };
}

/// Dispatches `n` to a const generic `N` (1…9).
macro_rules! with_n {
    ($n:expr, |$N:ident| $body:expr, _ => $fallback:expr) => {
        $crate::dispatch::with_size!($n, |$N| $body, _ => $fallback, [1 2 3 4 5 6 7 8 9])
    };
}

/// Dispatches `(n, m)` to const generics `N` (1…9), `M` (1…6): a `match` over `m` inside
/// each arm of the `match` over `n`, so a size out of range on either runs the fallback.
macro_rules! with_nm {
    ($n:expr, $m:expr, |$N:ident, $M:ident| $body:expr, _ => $fallback:expr) => {
        $crate::dispatch::with_n!(
            $n,
            |$N| $crate::dispatch::with_size!($m, |$M| $body, _ => $fallback, [1 2 3 4 5 6]),
            _ => $fallback
        )
    };
}

pub(crate) use {with_n, with_nm, with_size};

#[cfg(test)]
mod tests {
    use crate::convert::{MAX_M, MAX_N};

    /// Every size pair in range reaches its own arm with the right constants; every size out
    /// of range reaches the fallback.
    #[test]
    fn every_supported_size_dispatches_to_its_constants() {
        for n in 0..=MAX_N + 2 {
            for m in 0..=MAX_M + 2 {
                let got: Option<(usize, usize)> = with_nm!(n, m, |N, M| Some((N, M)), _ => None);
                let inside = (1..=MAX_N).contains(&n) && (1..=MAX_M).contains(&m);
                assert_eq!(got, inside.then_some((n, m)), "n = {n}, m = {m}");
            }
            let got: Option<usize> = with_n!(n, |N| Some(N), _ => None);
            assert_eq!(got, (1..=MAX_N).contains(&n).then_some(n), "n = {n}");
        }
    }
}
