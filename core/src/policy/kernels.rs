//! The matrix products of the forward and backward passes.
//!
//! One kernel, `C += A·B`, serves all three products (`y = x·Wᵀ + b`, the
//! weight gradients `xᵀ·δ` and the back-propagated errors `δ·W`). It is
//! register-blocked (tiles of `R` rows × [`NR`] columns kept in
//! accumulators that the compiler maps to SIMD registers: SSE2 on the portable
//! x86-64 target, simd128 on wasm32, and AVX2 or AVX-512F in the variants
//! chosen at run time by CPU feature detection, [`Kernel`]) but every
//! element `C[i][j]` is still the plain left-to-right sum
//! `(…((C[i][j] + A[i][0]·B[0][j]) + A[i][1]·B[1][j]) + …)` over `p`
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

    /// The order [`Kernel::best`] tries the variants in: AVX2 before AVX-512F.
    /// Measured side by side (`cargo bench -p tawdi --bench train`, tanh,
    /// n = 12,000, median of 7), the AVX2 variant was the faster on every host
    /// measured: 0.698 against 0.577 M samples/s on an Intel Xeon with AVX-512
    /// (2026-12-20, idle), 0.797 against 0.788 on the host of 2026-12-15
    /// (docs/performance.md); why the wider variant is slower was not
    /// measured. It stays compiled, tested for the same bits and benchmarked.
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

/// `c[i·ldc + j] += Σ_{p<k} a[i·ars + p·acs] · b[p·ldb + j]` for
/// `i < m`, `j < n`, `p` ascending. `A` is read through strides so that
/// both `x` and `xᵀ` are views of the same buffer. `pad` is scratch for
/// a column panel narrower than a tile. Computed by [`Kernel::current`].
#[allow(clippy::too_many_arguments)]
pub fn gemm_acc(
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
) {
    match Kernel::current() {
        #[cfg(target_arch = "x86_64")]
        Kernel::Avx512 if Kernel::Avx512.available() => x86::avx512(m, n, k, a, ars, acs, b, ldb, c, ldc, pad),
        #[cfg(target_arch = "x86_64")]
        Kernel::Avx2 if Kernel::Avx2.available() => x86::avx2(m, n, k, a, ars, acs, b, ldb, c, ldc, pad),
        _ => gemm_generic::<MR>(m, n, k, a, ars, acs, b, ldb, c, ldc, pad),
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
            ) {
                super::gemm_generic::<$rows>(m, n, k, a, ars, acs, b, ldb, c, ldc, pad)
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
            ) {
                assert!(std::arch::is_x86_feature_detected!($feature));
                // SAFETY: the only precondition of calling a function
                // compiled with `target_feature(enable = $feature)` is that
                // the CPU has that feature, checked on the line above. The
                // body is safe Rust.
                unsafe { $imp(m, n, k, a, ars, acs, b, ldb, c, ldc, pad) }
            }
        };
    }

    variant!(avx2, avx2_impl, "avx2", 4);
    variant!(avx512, avx512_impl, "avx512f", 8);
}

/// The kernel with tiles of `R` rows × [`NR`] columns.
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
) {
    if m == 0 || n == 0 || k == 0 {
        return;
    }
    let mut j0 = 0;
    while j0 < n {
        let nb = (n - j0).min(NR);
        if nb == NR {
            panel::<R, NR>(m, k, a, ars, acs, &b[j0..], ldb, &mut c[j0..], ldc, nb);
        } else {
            // Copy the narrow panel into a zero-padded one of width 4 or
            // NR; the padding columns are computed and thrown away.
            let w = if nb <= 4 { 4 } else { NR };
            pad.clear();
            pad.resize(k * w, 0.0);
            for p in 0..k {
                pad[p * w..p * w + nb].copy_from_slice(&b[p * ldb + j0..p * ldb + j0 + nb]);
            }
            if w == 4 {
                panel::<R, 4>(m, k, a, ars, acs, pad, 4, &mut c[j0..], ldc, nb);
            } else {
                panel::<R, NR>(m, k, a, ars, acs, pad, NR, &mut c[j0..], ldc, nb);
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
) {
    let mut i0 = 0;
    while i0 + R <= m {
        tile::<R, W>(k, &a[i0 * ars..], ars, acs, b, ldb, &mut c[i0 * ldc..], ldc, nb);
        i0 += R;
    }
    while i0 < m {
        tile::<1, W>(k, &a[i0 * ars..], ars, acs, b, ldb, &mut c[i0 * ldc..], ldc, nb);
        i0 += 1;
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
) {
    let mut acc = [[0.0f32; W]; R];
    for r in 0..R {
        acc[r][..nb].copy_from_slice(&c[r * ldc..r * ldc + nb]);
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
        c[r * ldc..r * ldc + nb].copy_from_slice(&acc[r][..nb]);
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
    /// panels) and for strided (transposed) views of `A`.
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
                for kernel in kernels::Kernel::ALL.into_iter().filter(|k| k.available()) {
                    let mut fast = c0.clone();
                    kernels::with_kernel(kernel, || {
                        kernels::gemm_acc(m, n, k, &a, ars, acs, &b, n, &mut fast, n, &mut pad)
                    });
                    assert_eq!(bits(&naive), bits(&fast), "{kernel:?}: m {m} n {n} k {k} transposed {transposed}");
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
