//! Dispatch from run-time sizes to the const-generic core: `with_nm!(n, m, |N, M| body,
//! _ => fallback)` expands to one `match` arm per supported `(N, M)` (N = 1…9, M = 1…6), in
//! which `N` and `M` are `const` items usable as const generic arguments; `with_n!` does the
//! same over `N` alone. The fallback arm handles sizes out of range.

/// Dispatches `(n, m)` to const generics `N` (1…9), `M` (1…6).
macro_rules! with_nm {
    ($n:expr, $m:expr, |$N:ident, $M:ident| $body:expr, _ => $fallback:expr) => {
        match ($n, $m) {
            (1, 1) => {
                const $N: usize = 1;
                const $M: usize = 1;
                $body
            }
            (1, 2) => {
                const $N: usize = 1;
                const $M: usize = 2;
                $body
            }
            (1, 3) => {
                const $N: usize = 1;
                const $M: usize = 3;
                $body
            }
            (1, 4) => {
                const $N: usize = 1;
                const $M: usize = 4;
                $body
            }
            (1, 5) => {
                const $N: usize = 1;
                const $M: usize = 5;
                $body
            }
            (1, 6) => {
                const $N: usize = 1;
                const $M: usize = 6;
                $body
            }
            (2, 1) => {
                const $N: usize = 2;
                const $M: usize = 1;
                $body
            }
            (2, 2) => {
                const $N: usize = 2;
                const $M: usize = 2;
                $body
            }
            (2, 3) => {
                const $N: usize = 2;
                const $M: usize = 3;
                $body
            }
            (2, 4) => {
                const $N: usize = 2;
                const $M: usize = 4;
                $body
            }
            (2, 5) => {
                const $N: usize = 2;
                const $M: usize = 5;
                $body
            }
            (2, 6) => {
                const $N: usize = 2;
                const $M: usize = 6;
                $body
            }
            (3, 1) => {
                const $N: usize = 3;
                const $M: usize = 1;
                $body
            }
            (3, 2) => {
                const $N: usize = 3;
                const $M: usize = 2;
                $body
            }
            (3, 3) => {
                const $N: usize = 3;
                const $M: usize = 3;
                $body
            }
            (3, 4) => {
                const $N: usize = 3;
                const $M: usize = 4;
                $body
            }
            (3, 5) => {
                const $N: usize = 3;
                const $M: usize = 5;
                $body
            }
            (3, 6) => {
                const $N: usize = 3;
                const $M: usize = 6;
                $body
            }
            (4, 1) => {
                const $N: usize = 4;
                const $M: usize = 1;
                $body
            }
            (4, 2) => {
                const $N: usize = 4;
                const $M: usize = 2;
                $body
            }
            (4, 3) => {
                const $N: usize = 4;
                const $M: usize = 3;
                $body
            }
            (4, 4) => {
                const $N: usize = 4;
                const $M: usize = 4;
                $body
            }
            (4, 5) => {
                const $N: usize = 4;
                const $M: usize = 5;
                $body
            }
            (4, 6) => {
                const $N: usize = 4;
                const $M: usize = 6;
                $body
            }
            (5, 1) => {
                const $N: usize = 5;
                const $M: usize = 1;
                $body
            }
            (5, 2) => {
                const $N: usize = 5;
                const $M: usize = 2;
                $body
            }
            (5, 3) => {
                const $N: usize = 5;
                const $M: usize = 3;
                $body
            }
            (5, 4) => {
                const $N: usize = 5;
                const $M: usize = 4;
                $body
            }
            (5, 5) => {
                const $N: usize = 5;
                const $M: usize = 5;
                $body
            }
            (5, 6) => {
                const $N: usize = 5;
                const $M: usize = 6;
                $body
            }
            (6, 1) => {
                const $N: usize = 6;
                const $M: usize = 1;
                $body
            }
            (6, 2) => {
                const $N: usize = 6;
                const $M: usize = 2;
                $body
            }
            (6, 3) => {
                const $N: usize = 6;
                const $M: usize = 3;
                $body
            }
            (6, 4) => {
                const $N: usize = 6;
                const $M: usize = 4;
                $body
            }
            (6, 5) => {
                const $N: usize = 6;
                const $M: usize = 5;
                $body
            }
            (6, 6) => {
                const $N: usize = 6;
                const $M: usize = 6;
                $body
            }
            (7, 1) => {
                const $N: usize = 7;
                const $M: usize = 1;
                $body
            }
            (7, 2) => {
                const $N: usize = 7;
                const $M: usize = 2;
                $body
            }
            (7, 3) => {
                const $N: usize = 7;
                const $M: usize = 3;
                $body
            }
            (7, 4) => {
                const $N: usize = 7;
                const $M: usize = 4;
                $body
            }
            (7, 5) => {
                const $N: usize = 7;
                const $M: usize = 5;
                $body
            }
            (7, 6) => {
                const $N: usize = 7;
                const $M: usize = 6;
                $body
            }
            (8, 1) => {
                const $N: usize = 8;
                const $M: usize = 1;
                $body
            }
            (8, 2) => {
                const $N: usize = 8;
                const $M: usize = 2;
                $body
            }
            (8, 3) => {
                const $N: usize = 8;
                const $M: usize = 3;
                $body
            }
            (8, 4) => {
                const $N: usize = 8;
                const $M: usize = 4;
                $body
            }
            (8, 5) => {
                const $N: usize = 8;
                const $M: usize = 5;
                $body
            }
            (8, 6) => {
                const $N: usize = 8;
                const $M: usize = 6;
                $body
            }
            (9, 1) => {
                const $N: usize = 9;
                const $M: usize = 1;
                $body
            }
            (9, 2) => {
                const $N: usize = 9;
                const $M: usize = 2;
                $body
            }
            (9, 3) => {
                const $N: usize = 9;
                const $M: usize = 3;
                $body
            }
            (9, 4) => {
                const $N: usize = 9;
                const $M: usize = 4;
                $body
            }
            (9, 5) => {
                const $N: usize = 9;
                const $M: usize = 5;
                $body
            }
            (9, 6) => {
                const $N: usize = 9;
                const $M: usize = 6;
                $body
            }
            _ => $fallback,
        }
    };
}

/// Dispatches `n` to a const generic `N` (1…9).
macro_rules! with_n {
    ($n:expr, |$N:ident| $body:expr, _ => $fallback:expr) => {
        match $n {
            1 => {
                const $N: usize = 1;
                $body
            }
            2 => {
                const $N: usize = 2;
                $body
            }
            3 => {
                const $N: usize = 3;
                $body
            }
            4 => {
                const $N: usize = 4;
                $body
            }
            5 => {
                const $N: usize = 5;
                $body
            }
            6 => {
                const $N: usize = 6;
                $body
            }
            7 => {
                const $N: usize = 7;
                $body
            }
            8 => {
                const $N: usize = 8;
                $body
            }
            9 => {
                const $N: usize = 9;
                $body
            }
            _ => $fallback,
        }
    };
}

pub(crate) use {with_n, with_nm};
