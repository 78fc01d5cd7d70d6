//! Train descriptors laid out eight to a block, word-major (`block[w][lane]` is word `w` of
//! descriptor `8·block + lane`), so that one pass of AVX-512 `vpopcntq` measures a query
//! against eight train descriptors at once, and the running nearest-two search stays in
//! vector registers (one best and one second per lane, merged at the end).
//!
//! Written with intrinsics because the compiler does not vectorize the scalar scan: its
//! running minimum is a loop-carried dependency, and enabling `avx512vpopcntdq` on it gained
//! nothing (BENCH_NOTES.md, "Hardware popcount"). The kernel is chosen at run time; CPUs
//! without AVX-512 VPOPCNTDQ scan the same layout with scalar `popcnt`. Both give the answer
//! of a linear scan exactly, ties going to the lowest index.

use crate::features::Descriptor;

const LANES: usize = 8;
/// Eight descriptors, word-major.
type Block = [[u64; LANES]; 4];

/// Descriptors stored for the nearest-two scan.
#[derive(Debug, Clone, Default)]
pub(super) struct DescriptorBlocks {
    blocks: Vec<Block>,
    len: usize,
}

impl DescriptorBlocks {
    pub fn new(descriptors: &[Descriptor]) -> Self {
        let mut blocks = vec![[[0u64; LANES]; 4]; descriptors.len().div_ceil(LANES)];
        for (i, d) in descriptors.iter().enumerate() {
            for (w, word) in d.iter().enumerate() {
                blocks[i / LANES][w][i % LANES] = *word;
            }
        }
        Self { blocks, len: descriptors.len() }
    }

    pub fn len(&self) -> usize {
        self.len
    }

    /// Nearest and second-nearest descriptor to `q`: `(index, best, second)`, as a linear scan
    /// keeping the first of equals finds them; `best` and `second` are `u32::MAX` where there
    /// are fewer than one or two descriptors.
    pub fn best_two(&self, q: &Descriptor) -> (usize, u32, u32) {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f") && std::arch::is_x86_feature_detected!("avx512vpopcntdq")
            {
                // SAFETY: the CPU has AVX-512F and VPOPCNTDQ, checked on the line above, which is
                // all `#[target_feature(enable = "avx512f,avx512vpopcntdq")]` asks of the caller.
                return unsafe { best_two_avx512(&self.blocks, self.len, q) };
            }
            if std::arch::is_x86_feature_detected!("popcnt") {
                // SAFETY: the CPU has `popcnt`, checked on the line above.
                return unsafe { best_two_popcnt(&self.blocks, self.len, q) };
            }
        }
        best_two_scalar(&self.blocks, self.len, q)
    }
}

/// The linear scan over the blocked layout.
#[inline(always)]
fn best_two_scalar(blocks: &[Block], len: usize, q: &Descriptor) -> (usize, u32, u32) {
    let (mut best_i, mut best, mut second) = (0usize, u32::MAX, u32::MAX);
    for i in 0..len {
        let (block, lane) = (&blocks[i / LANES], i % LANES);
        let d = (0..4).map(|w| (block[w][lane] ^ q[w]).count_ones()).sum::<u32>();
        if d < best {
            second = best;
            best = d;
            best_i = i;
        } else if d < second {
            second = d;
        }
    }
    (best_i, best, second)
}

/// [`best_two_scalar`] compiled with the `popcnt` instruction.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "popcnt")]
fn best_two_popcnt(blocks: &[Block], len: usize, q: &Descriptor) -> (usize, u32, u32) {
    best_two_scalar(blocks, len, q)
}

/// Eight distances per step; per lane a running best, second and the block of the best.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512vpopcntdq")]
fn best_two_avx512(blocks: &[Block], len: usize, q: &Descriptor) -> (usize, u32, u32) {
    use std::arch::x86_64::{
        __m512i, _mm512_add_epi64, _mm512_cmplt_epu64_mask, _mm512_loadu_si512, _mm512_mask_blend_epi64,
        _mm512_mask_set1_epi64, _mm512_max_epu64, _mm512_min_epu64, _mm512_popcnt_epi64, _mm512_set1_epi64,
        _mm512_setzero_si512, _mm512_storeu_si512, _mm512_xor_si512,
    };
    let query = q.map(|w| _mm512_set1_epi64(w as i64));
    let far = _mm512_set1_epi64(i64::from(u32::MAX));
    let (mut best, mut second, mut block_of_best) = (far, far, _mm512_setzero_si512());
    for (b, block) in blocks.iter().enumerate() {
        // SAFETY: `block[w]` is 8 u64 = 64 bytes, the width of an unaligned 512-bit load.
        let word = |w: usize| {
            let train = unsafe { _mm512_loadu_si512(block[w].as_ptr().cast::<__m512i>()) };
            _mm512_popcnt_epi64(_mm512_xor_si512(train, query[w]))
        };
        let mut d = _mm512_add_epi64(_mm512_add_epi64(word(0), word(1)), _mm512_add_epi64(word(2), word(3)));
        let valid = len - b * LANES;
        if valid < LANES {
            // The last block's empty lanes are never nearer than anything.
            d = _mm512_mask_blend_epi64(((1u16 << valid) - 1) as u8, far, d);
        }
        let closer = _mm512_cmplt_epu64_mask(d, best);
        second = _mm512_min_epu64(second, _mm512_max_epu64(best, d));
        best = _mm512_min_epu64(best, d);
        block_of_best = _mm512_mask_set1_epi64(block_of_best, closer, b as i64);
    }
    let lanes = |v: __m512i| {
        let mut out = [0u64; LANES];
        // SAFETY: `out` is 64 bytes, the width of an unaligned 512-bit store.
        unsafe { _mm512_storeu_si512(out.as_mut_ptr().cast::<__m512i>(), v) };
        out
    };
    let (best, second, block_of_best) = (lanes(best), lanes(second), lanes(block_of_best));
    let index = |lane: usize| block_of_best[lane] as usize * LANES + lane;
    let winner = (0..LANES).min_by_key(|&lane| (best[lane], index(lane))).unwrap_or(0);
    let runner_up = (0..LANES).filter(|&lane| lane != winner).map(|lane| best[lane]).fold(second[winner], u64::min);
    (index(winner), best[winner] as u32, runner_up as u32)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::matching::hamming;
    use proptest::prelude::*;

    /// The plain linear scan on the plain layout: the oracle.
    fn linear(q: &Descriptor, train: &[Descriptor]) -> (usize, u32, u32) {
        let (mut best_i, mut best, mut second) = (0, u32::MAX, u32::MAX);
        for (i, t) in train.iter().enumerate() {
            let d = hamming(q, t);
            if d < best {
                (second, best, best_i) = (best, d, i);
            } else if d < second {
                second = d;
            }
        }
        (best_i, best, second)
    }

    /// Mostly one of a few small words, so that distances tie often; sometimes any word.
    fn word() -> impl Strategy<Value = u64> {
        prop_oneof![3 => 0u64..6, 1 => any::<u64>()]
    }

    proptest! {
        /// Every length from empty to past two
        /// blocks, so the partial last block is covered.
        #[test]
        fn blocked_scan_is_the_linear_scan(
            train in proptest::collection::vec(proptest::array::uniform4(word()), 0..20),
            q in proptest::array::uniform4(word()),
        ) {
            let blocks = DescriptorBlocks::new(&train);
            prop_assert_eq!(blocks.best_two(&q), linear(&q, &train));
            prop_assert_eq!(best_two_scalar(&blocks.blocks, blocks.len, &q), linear(&q, &train));
        }
    }
}
