//! The matrix products of the forward and backward passes.
//!
//! One kernel, `C = start + A·B`, serves all three products (`y = x·Wᵀ + b`
//! starting from the bias row, the weight gradients `xᵀ·δ` starting from
//! zero and the back-propagated errors `δ·W`, [`Start`]). It is
//! register-blocked (tiles of `R` rows × [`NR`] columns kept in
//! accumulators that the compiler maps to SIMD registers: SSE2 on the portable
//! x86-64 target, simd128 on wasm32, and AVX2 or AVX-512F in the variants
//! chosen at run time by CPU feature detection, [`Kernel`]) but every
//! element `C[i][j]` is still the plain left-to-right sum
//! `(…((S[i][j] + A[i][0]·B[0][j]) + A[i][1]·B[1][j]) + …)` over `p`
//! ascending, with separate multiplications and additions (Rust never
//! contracts them into FMA). The result is therefore bit for bit that of the
//! naive triple loop, whatever the tile sizes and whatever SIMD width the
//! target has: native and wasm32 give the same numbers.

/// Rows of a register tile of the portable kernel.
pub const MR: usize = 2;
/// Columns of a register tile (a multiple of 4, the SIMD width of SSE2
/// and simd128).
pub const NR: usize = 16;

/// The compiled variants of the kernel. Every variant computes every
/// element in the same order (module docs), so all give the same bits;
/// they differ in SIMD width and in the tile height that the wider
/// registers allow.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kernel {
    /// The target's baseline (SSE2 on x86-64, simd128 or scalar on wasm32),
    /// 2 × 16 tiles.
    Portable,
    /// x86-64 with AVX2 (no FMA), 4 × 16 tiles.
    Avx2,
    /// x86-64 with AVX-512F (no FMA), 8 × 16 tiles.
    Avx512,
}

impl Kernel {
    /// Every variant, portable first.
    pub const ALL: [Kernel; 3] = [Kernel::Portable, Kernel::Avx2, Kernel::Avx512];

    /// Whether this CPU can run the variant (CPU feature detection,
    /// `cpuid`, on x86-64; only the portable one elsewhere).
    pub fn available(self) -> bool {
        match self {
            Kernel::Portable => true,
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx2 => std::arch::is_x86_feature_detected!("avx2"),
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx512 => std::arch::is_x86_feature_detected!("avx512f"),
            #[cfg(not(target_arch = "x86_64"))]
            _ => false,
        }
    }

    /// The order [`Kernel::best`] tries the variants in: AVX2 before AVX-512F,
    /// the faster of the two side by side on every host measured (the
    /// figures and their dates: docs/performance.md, "Kernel variants chosen
    /// at run time").
    /// AVX-512F stays compiled, tested for the same bits and benchmarked.
    pub const PREFERENCE: [Kernel; 3] = [Kernel::Avx2, Kernel::Avx512, Kernel::Portable];

    /// The fastest variant this CPU runs: the first available one of
    /// [`Kernel::PREFERENCE`] (detected once).
    pub fn best() -> Kernel {
        static BEST: std::sync::OnceLock<Kernel> = std::sync::OnceLock::new();
        *BEST.get_or_init(|| Kernel::PREFERENCE.into_iter().find(|k| k.available()).unwrap_or(Kernel::Portable))
    }

    /// The variant in use on this thread: [`Kernel::best`] unless
    /// [`with_kernel`] chose another.
    pub fn current() -> Kernel {
        CHOSEN.with(|c| c.get()).unwrap_or_else(Kernel::best)
    }

    pub fn name(self) -> &'static str {
        match self {
            Kernel::Portable => "portable",
            Kernel::Avx2 => "avx2",
            Kernel::Avx512 => "avx512f",
        }
    }
}

std::thread_local! {
    static CHOSEN: std::cell::Cell<Option<Kernel>> = const { std::cell::Cell::new(None) };
}

/// Run `f` with every product on this thread computed by `kernel` (for
/// the bit-identity tests and the benchmark); an unavailable variant
/// falls back to the portable one.
pub fn with_kernel<T>(kernel: Kernel, f: impl FnOnce() -> T) -> T {
    let previous = CHOSEN.with(|c| c.replace(Some(kernel)));
    let out = f();
    CHOSEN.with(|c| c.set(previous));
    out
}

/// Work that [`with_simd`] compiles for the SIMD width of the kernel in use.
///
/// The implementation of [`SimdWork::run`] must be `#[inline(always)]`, and
/// so must its callees down to the loops: a call that is not inlined runs
/// the portable code. (A closure or a function item passed as `impl FnOnce`
/// was measured not to be inlined: rustc calls it through a shim.)
pub trait SimdWork {
    type Output;
    fn run(self) -> Self::Output;
}

/// `work.run()` compiled for the SIMD width of [`Kernel::current`]: on
/// x86-64 with AVX2 or AVX-512F, the work is inlined into a function
/// compiled with that feature, so that its element-wise loops (activations,
/// their derivatives, Adam) use the wider registers too, not only the
/// matrix products. The bits do not change: the loops are the same separate
/// IEEE operations (`+`, `·`, `/`, `√`, min/max) at any width, never FMA
/// (checked by `every_kernel_variant_trains_the_portable_policy_bit_for_bit`).
#[inline(always)]
pub fn with_simd<W: SimdWork>(work: W) -> W::Output {
    match Kernel::current() {
        #[cfg(target_arch = "x86_64")]
        Kernel::Avx512 if Kernel::Avx512.available() => x86::run_avx512(work),
        #[cfg(target_arch = "x86_64")]
        Kernel::Avx2 if Kernel::Avx2.available() => x86::run_avx2(work),
        _ => work.run(),
    }
}

/// What the accumulators of [`gemm`] start from: every element is then
/// `start(i, j) + Σ_p A[i][p]·B[p][j]`, summed left to right from it.
#[derive(Clone, Copy, Debug)]
pub enum Start<'a> {
    /// `C`'s own values (`C += A·B`).
    C,
    /// Zero (`C = A·B`): the weight gradients.
    Zero,
    /// The same row in every row of `C` (`C = 1·rowᵀ + A·B`, `row.len() ≥ n`):
    /// a layer's bias, so that `y[r][o] = (…(b[o] + x[r][0]·W[o][0]) + …)`.
    Row(&'a [f32]),
}

impl Start<'_> {
    /// This start for the columns from `j0` on.
    #[inline(always)]
    fn at_column(self, j0: usize) -> Self {
        match self {
            Start::Row(row) => Start::Row(&row[j0..]),
            other => other,
        }
    }
}

/// `c[i·ldc + j] = start(i, j) + Σ_{p<k} a[i·ars + p·acs] · b[p·ldb + j]`
/// for `i < m`, `j < n`, `p` ascending ([`Start`]). `A` is read through strides so that
/// both `x` and `xᵀ` are views of the same buffer. `pad` is scratch for
/// a column panel narrower than a tile. Computed by [`Kernel::current`].
#[allow(clippy::too_many_arguments)]
pub fn gemm(
    m: usize,
    n: usize,
    k: usize,
    a: &[f32],
    ars: usize,
    acs: usize,
    b: &[f32],
    ldb: usize,
    c: &mut [f32],
    ldc: usize,
    pad: &mut Vec<f32>,
    start: Start<'_>,
) {
    match Kernel::current() {
        #[cfg(target_arch = "x86_64")]
        Kernel::Avx512 if Kernel::Avx512.available() => x86::avx512(m, n, k, a, ars, acs, b, ldb, c, ldc, pad, start),
        #[cfg(target_arch = "x86_64")]
        Kernel::Avx2 if Kernel::Avx2.available() => x86::avx2(m, n, k, a, ars, acs, b, ldb, c, ldc, pad, start),
        _ => gemm_generic::<MR>(m, n, k, a, ars, acs, b, ldb, c, ldc, pad, start),
    }
}

/// The variants for x86-64 CPU features: the same generic kernel,
/// compiled with AVX2 or AVX-512F enabled (never FMA, so that the
/// multiplications and additions stay separate and round as the portable
/// build's do).
#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code)]
mod x86 {
    /// `$name`: the generic kernel with `$rows`-row tiles, compiled with
    /// `$feature` enabled (`$imp`), called after checking the CPU has it.
    macro_rules! variant {
        ($name:ident, $imp:ident, $feature:tt, $rows:literal) => {
            #[target_feature(enable = $feature)]
            #[allow(clippy::too_many_arguments)]
            fn $imp(
                m: usize,
                n: usize,
                k: usize,
                a: &[f32],
                ars: usize,
                acs: usize,
                b: &[f32],
                ldb: usize,
                c: &mut [f32],
                ldc: usize,
                pad: &mut Vec<f32>,
                start: super::Start<'_>,
            ) {
                super::gemm_generic::<$rows>(m, n, k, a, ars, acs, b, ldb, c, ldc, pad, start)
            }

            #[allow(clippy::too_many_arguments)]
            pub fn $name(
                m: usize,
                n: usize,
                k: usize,
                a: &[f32],
                ars: usize,
                acs: usize,
                b: &[f32],
                ldb: usize,
                c: &mut [f32],
                ldc: usize,
                pad: &mut Vec<f32>,
                start: super::Start<'_>,
            ) {
                assert!(std::arch::is_x86_feature_detected!($feature));
                // SAFETY: the only precondition of calling a function
                // compiled with `target_feature(enable = $feature)` is that
                // the CPU has that feature, checked on the line above. The
                // body is safe Rust.
                unsafe { $imp(m, n, k, a, ars, acs, b, ldb, c, ldc, pad, start) }
            }
        };
    }

    variant!(avx2, avx2_impl, "avx2", 4);
    variant!(avx512, avx512_impl, "avx512f", 8);

    /// `$name(work)`: `work.run()` inlined into a function compiled with `$feature`
    /// ([`super::with_simd`]), called after checking the CPU has it.
    macro_rules! runner {
        ($name:ident, $imp:ident, $feature:tt) => {
            #[target_feature(enable = $feature)]
            #[inline]
            fn $imp<W: super::SimdWork>(work: W) -> W::Output {
                work.run()
            }

            #[inline(always)]
            pub fn $name<W: super::SimdWork>(work: W) -> W::Output {
                assert!(std::arch::is_x86_feature_detected!($feature));
                // SAFETY: as for the kernel variants above: the CPU has
                // `$feature` (checked on the line above), and `run` is safe Rust.
                unsafe { $imp(work) }
            }
        };
    }

    runner!(run_avx2, run_avx2_impl, "avx2");
    runner!(run_avx512, run_avx512_impl, "avx512f");
}

/// Depth of a block of the inner dimension ([`gemm_generic`]).
const KC: usize = 64;

/// The kernel with tiles of `R` rows × [`NR`] columns, over the inner
/// dimension in blocks of [`KC`]: each block continues every element's sum
/// from where the previous one stored it (`Start::C`), so the order of the
/// additions, and the bits, are those of one pass; a tile's rows of `A` and
/// `B` then stay in the L1 cache across the tiles of a block.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn gemm_generic<const R: usize>(
    m: usize,
    n: usize,
    k: usize,
    a: &[f32],
    ars: usize,
    acs: usize,
    b: &[f32],
    ldb: usize,
    c: &mut [f32],
    ldc: usize,
    pad: &mut Vec<f32>,
    start: Start<'_>,
) {
    if k <= KC || m == 0 || n == 0 {
        return gemm_block::<R>(m, n, k, a, ars, acs, b, ldb, c, ldc, pad, start);
    }
    let mut p0 = 0;
    let mut from = start;
    while p0 < k {
        let kb = (k - p0).min(KC);
        gemm_block::<R>(m, n, kb, &a[p0 * acs..], ars, acs, &b[p0 * ldb..], ldb, c, ldc, pad, from);
        from = Start::C;
        p0 += kb;
    }
}

/// One pass of the kernel over the whole inner dimension `k`.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn gemm_block<const R: usize>(
    m: usize,
    n: usize,
    k: usize,
    a: &[f32],
    ars: usize,
    acs: usize,
    b: &[f32],
    ldb: usize,
    c: &mut [f32],
    ldc: usize,
    pad: &mut Vec<f32>,
    start: Start<'_>,
) {
    if m == 0 || n == 0 {
        return;
    }
    if k == 0 {
        // No products: C is its start.
        for i in 0..m {
            let ci = &mut c[i * ldc..i * ldc + n];
            match start {
                Start::C => {}
                Start::Zero => ci.fill(0.0),
                Start::Row(row) => ci.copy_from_slice(&row[..n]),
            }
        }
        return;
    }
    let mut j0 = 0;
    while j0 < n {
        let nb = (n - j0).min(NR);
        if nb == NR {
            panel::<R, NR>(m, k, a, ars, acs, &b[j0..], ldb, &mut c[j0..], ldc, nb, start.at_column(j0));
        } else {
            // Copy the narrow panel into a zero-padded one of width 4 or
            // NR; the padding columns are computed and thrown away.
            let w = if nb <= 4 { 4 } else { NR };
            pad.clear();
            pad.resize(k * w, 0.0);
            for p in 0..k {
                pad[p * w..p * w + nb].copy_from_slice(&b[p * ldb + j0..p * ldb + j0 + nb]);
            }
            if w == 4 && R >= 4 {
                pair_panel::<R>(m, k, a, ars, acs, pad, &mut c[j0..], ldc, nb, start.at_column(j0));
            } else if w == 4 {
                panel::<R, 4>(m, k, a, ars, acs, pad, 4, &mut c[j0..], ldc, nb, start.at_column(j0));
            } else {
                panel::<R, NR>(m, k, a, ars, acs, pad, NR, &mut c[j0..], ldc, nb, start.at_column(j0));
            }
        }
        j0 += nb;
    }
}

/// All rows of one column panel of width `W` (of which `nb` are real),
/// in tiles of `R` rows, then single rows.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn panel<const R: usize, const W: usize>(
    m: usize,
    k: usize,
    a: &[f32],
    ars: usize,
    acs: usize,
    b: &[f32],
    ldb: usize,
    c: &mut [f32],
    ldc: usize,
    nb: usize,
    start: Start<'_>,
) {
    let mut i0 = 0;
    while i0 + R <= m {
        tile::<R, W>(k, &a[i0 * ars..], ars, acs, b, ldb, &mut c[i0 * ldc..], ldc, nb, start);
        i0 += R;
    }
    while i0 < m {
        tile::<1, W>(k, &a[i0 * ars..], ars, acs, b, ldb, &mut c[i0 * ldc..], ldc, nb, start);
        i0 += 1;
    }
}
/// All rows of a panel of width 4 (of which `nb` are real; `b` has rows of
/// 4) in tiles of `2P` rows that pair rows in 8-lane accumulators
/// ([`pair_tile`]), then single rows. For the variants with 256-bit or wider
/// registers, where a 4-wide accumulator per row would leave half of each
/// register empty and too few independent sums to keep the units busy (the
/// last layer's 3 outputs ran at a quarter of the 64-wide products'
/// GFLOP/s; the bench's table of the products of a training step,
/// docs/bench.md and docs/performance.md).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn pair_panel<const P: usize>(
    m: usize,
    k: usize,
    a: &[f32],
    ars: usize,
    acs: usize,
    b: &[f32],
    c: &mut [f32],
    ldc: usize,
    nb: usize,
    start: Start<'_>,
) {
    let mut i0 = 0;
    while i0 + 2 * P <= m {
        pair_tile::<P>(k, &a[i0 * ars..], ars, acs, b, &mut c[i0 * ldc..], ldc, nb, start);
        i0 += 2 * P;
    }
    while i0 < m {
        tile::<1, 4>(k, &a[i0 * ars..], ars, acs, b, 4, &mut c[i0 * ldc..], ldc, nb, start);
        i0 += 1;
    }
}

/// One tile of `2P` rows × 4 columns: rows `2q` and `2q + 1` share the
/// accumulator `acc[q]` (lanes 0–3 and 4–7). Every element is still summed
/// from its start over `p` ascending, as in [`tile`].
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn pair_tile<const P: usize>(
    k: usize,
    a: &[f32],
    ars: usize,
    acs: usize,
    b: &[f32],
    c: &mut [f32],
    ldc: usize,
    nb: usize,
    start: Start<'_>,
) {
    let mut acc = [[0.0f32; 8]; P];
    for q in 0..P {
        for half in 0..2 {
            let r = 2 * q + half;
            let lanes = &mut acc[q][4 * half..4 * half + 4];
            match start {
                Start::C => copy_prefix::<4>(lanes, &c[r * ldc..], nb),
                Start::Zero => {}
                Start::Row(row) => copy_prefix::<4>(lanes, row, nb),
            }
        }
    }
    // The last element any (r, p) reads; checked once (as in `tile`).
    assert!((2 * P - 1) * ars + (k - 1) * acs < a.len() && k * 4 <= b.len());
    for p in 0..k {
        let b4: &[f32; 4] = b[p * 4..p * 4 + 4].try_into().expect("4 columns");
        let bb = [b4[0], b4[1], b4[2], b4[3], b4[0], b4[1], b4[2], b4[3]];
        for q in 0..P {
            let x0 = a[2 * q * ars + p * acs];
            let x1 = a[(2 * q + 1) * ars + p * acs];
            let xx = [x0, x0, x0, x0, x1, x1, x1, x1];
            for l in 0..8 {
                acc[q][l] += xx[l] * bb[l];
            }
        }
    }
    for q in 0..P {
        for half in 0..2 {
            let r = 2 * q + half;
            copy_prefix::<4>(&mut c[r * ldc..], &acc[q][4 * half..], nb);
        }
    }
}

/// `dst[..nb] = src[..nb]`, as moves of a constant size when `nb` is a
/// tile's width `W` or at most 4 (the 3 outputs): a copy of a variable size
/// is a call to `memcpy`, which costs as much as the arithmetic of a narrow
/// tile.
#[inline(always)]
fn copy_prefix<const W: usize>(dst: &mut [f32], src: &[f32], nb: usize) {
    if nb == W {
        return dst[..W].copy_from_slice(&src[..W]);
    }
    match nb {
        4 => dst[..4].copy_from_slice(&src[..4]),
        3 => dst[..3].copy_from_slice(&src[..3]),
        2 => dst[..2].copy_from_slice(&src[..2]),
        1 => dst[0] = src[0],
        _ => dst[..nb].copy_from_slice(&src[..nb]),
    }
}

/// One `R × W` tile: accumulators loaded from `c`, `k` rank-1 updates,
/// stored back (only the first `nb` columns).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn tile<const R: usize, const W: usize>(
    k: usize,
    a: &[f32],
    ars: usize,
    acs: usize,
    b: &[f32],
    ldb: usize,
    c: &mut [f32],
    ldc: usize,
    nb: usize,
    start: Start<'_>,
) {
    let mut acc = [[0.0f32; W]; R];
    match start {
        Start::C => {
            for r in 0..R {
                copy_prefix::<W>(&mut acc[r], &c[r * ldc..], nb);
            }
        }
        Start::Zero => {}
        Start::Row(row) => {
            let mut first = [0.0f32; W];
            copy_prefix::<W>(&mut first, row, nb);
            acc = [first; R];
        }
    }
    // The last element any (r, p) reads; checked once so that the loop
    // below has no bounds checks the optimiser cannot remove.
    assert!((R - 1) * ars + (k - 1) * acs < a.len() && (k - 1) * ldb + W <= b.len());
    for p in 0..k {
        let bp: &[f32; W] = b[p * ldb..p * ldb + W].try_into().expect("W columns");
        for r in 0..R {
            let x = a[r * ars + p * acs];
            for j in 0..W {
                acc[r][j] += x * bp[j];
            }
        }
    }
    for r in 0..R {
        copy_prefix::<W>(&mut c[r * ldc..], &acc[r], nb);
    }
}

#[cfg(test)]
mod tests {
    use crate::policy::tests::toy_data;
    use crate::policy::{PolicyConfig, kernels, train};
    use crate::rng::rng_from_seed;
    use rand::Rng;

    /// The register-blocked product is the naive triple loop bit for bit,
    /// for every shape (full tiles, row and column remainders, narrow
    /// panels, inner dimensions of several blocks), for strided (transposed)
    /// views of `A` and for every start.
    #[test]
    fn blocked_gemm_equals_naive_loops_bit_for_bit() {
        let mut rng = rng_from_seed(17);
        let mut pad = Vec::new();
        for &(m, n, k) in &[
            (1, 1, 1),
            (1, 3, 64),
            (7, 3, 5),
            (256, 64, 31),
            (31, 64, 256),
            (5, 17, 9),
            (3, 33, 2),
            (2, 16, 1),
            (9, 20, 4),
            (19, 3, 37),
            (9, 20, 150),
            (19, 3, 130),
            (35, 2, 7),
            (16, 4, 9),
            (4, 5, 0),
        ] {
            for transposed in [false, true] {
                let a: Vec<f32> = (0..m * k).map(|_| rng.random_range(-3.0f32..3.0)).collect();
                let b: Vec<f32> = (0..k * n).map(|_| rng.random_range(-3.0f32..3.0)).collect();
                let c0: Vec<f32> = (0..m * n).map(|_| rng.random_range(-1.0f32..1.0)).collect();
                // A(i, p) is a[i * k + p] (row-major) or a[p * m + i] (a view of Aᵀ).
                let (ars, acs) = if transposed { (1, m) } else { (k, 1) };
                let mut naive = c0.clone();
                for i in 0..m {
                    for j in 0..n {
                        let mut s = naive[i * n + j];
                        for p in 0..k {
                            s += a[i * ars + p * acs] * b[p * n + j];
                        }
                        naive[i * n + j] = s;
                    }
                }
                let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                // The other starts: the naive loops from zero and from a row
                // (C's first row), and C's old values must not leak in.
                let row: Vec<f32> = c0[..n].to_vec();
                let from = |s: &dyn Fn(usize) -> f32| {
                    let mut out = vec![0.0f32; m * n];
                    for i in 0..m {
                        for j in 0..n {
                            let mut acc = s(j);
                            for p in 0..k {
                                acc += a[i * ars + p * acs] * b[p * n + j];
                            }
                            out[i * n + j] = acc;
                        }
                    }
                    out
                };
                let cases = [
                    (kernels::Start::C, naive.clone()),
                    (kernels::Start::Zero, from(&|_| 0.0)),
                    (kernels::Start::Row(&row), from(&|j| row[j])),
                ];
                for kernel in kernels::Kernel::ALL.into_iter().filter(|k| k.available()) {
                    for (start, want) in &cases {
                        let mut fast = c0.clone();
                        kernels::with_kernel(kernel, || {
                            kernels::gemm(m, n, k, &a, ars, acs, &b, n, &mut fast, n, &mut pad, *start)
                        });
                        assert_eq!(
                            bits(want),
                            bits(&fast),
                            "{kernel:?} {start:?}: m {m} n {n} k {k} transposed {transposed}"
                        );
                    }
                }
            }
        }
    }

    /// The variant chosen at run time is one this CPU runs, picked by the
    /// measured preference rather than by width.
    #[test]
    fn the_chosen_kernel_runs_here_and_every_variant_is_in_the_preference_once() {
        assert!(kernels::Kernel::best().available());
        for k in kernels::Kernel::ALL {
            assert_eq!(kernels::Kernel::PREFERENCE.iter().filter(|p| **p == k).count(), 1, "{k:?}");
        }
        // The first available variant of the preference, not the widest.
        let first = kernels::Kernel::PREFERENCE.into_iter().find(|k| k.available());
        assert_eq!(Some(kernels::Kernel::best()), first);
    }

    /// Every kernel variant this CPU has trains the same policy, bit for
    /// bit, as the portable one (variants the CPU lacks are skipped, and
    /// said so).
    #[test]
    fn every_kernel_variant_trains_the_portable_policy_bit_for_bit() {
        let config = PolicyConfig { epochs: 3, batch_size: 32, hidden: vec![64, 64], ..Default::default() };
        let data = toy_data(300, true, 5);
        let portable = kernels::with_kernel(kernels::Kernel::Portable, || train(&config, data.clone(), 9).unwrap());
        for kernel in kernels::Kernel::ALL {
            if !kernel.available() {
                println!("{}: not on this CPU, skipped", kernel.name());
                continue;
            }
            let other = kernels::with_kernel(kernel, || train(&config, data.clone(), 9).unwrap());
            assert_eq!(portable.0.to_safetensors(), other.0.to_safetensors(), "{}", kernel.name());
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&portable.1), bits(&other.1), "{}: losses", kernel.name());
            println!("{}: same bits as portable", kernel.name());
        }
    }
}
