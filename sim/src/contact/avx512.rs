//! The contact loop written out on AVX-512's 8 f64 lanes, through `pulp`'s safe tokens (its
//! intrinsics are safe to call once a token proves the CPU has the features, so this crate
//! still has no `unsafe`). It computes what `kernel::entry_forces` computes, operation for
//! operation, so the forces are the same bit for bit; it differs in how the lanes get their
//! disks' values. The compiler's loop gathers all ten (x, y, v_x, v_y, ω of i and of j), about
//! half its time. Here the owner's come from one load of 8 consecutive disks and a permute
//! (entries are sorted by owner, so 8 entries almost always span fewer than 8 grains), and j's
//! from eight scalar loads each, which this CPU runs faster than a gather.

use core::arch::x86_64::{__m256i, __m512d, __m512i, __mmask8, _CMP_GT_OQ, _CMP_LT_OQ};

use pulp::bytemuck::{cast, cast_slice, cast_slice_mut};
use pulp::core_arch::x86::{Avx512dq, Avx512f};
use pulp::x86::V4;

use super::kernel::{self, ContactStats, KernelInput};
use super::law::ContactLaw;

/// The tokens of the features the loop uses, with the few operations it needs by name.
#[derive(Clone, Copy)]
struct Lanes {
    f: Avx512f,
    dq: Avx512dq,
}

impl Lanes {
    #[inline(always)]
    fn splat(self, v: f64) -> __m512d {
        self.f._mm512_set1_pd(v)
    }
    #[inline(always)]
    fn add(self, a: __m512d, b: __m512d) -> __m512d {
        self.f._mm512_add_pd(a, b)
    }
    #[inline(always)]
    fn sub(self, a: __m512d, b: __m512d) -> __m512d {
        self.f._mm512_sub_pd(a, b)
    }
    #[inline(always)]
    fn mul(self, a: __m512d, b: __m512d) -> __m512d {
        self.f._mm512_mul_pd(a, b)
    }
    /// −a, as a sign flip (not 0 − a, which differs at ±0).
    #[inline(always)]
    fn neg(self, a: __m512d) -> __m512d {
        self.dq._mm512_xor_pd(a, self.splat(-0.0))
    }
    /// `magnitude` with the sign of `sign`, as `f64::copysign`.
    #[inline(always)]
    fn copysign(self, magnitude: __m512d, sign: __m512d) -> __m512d {
        let bit = self.splat(-0.0);
        self.dq._mm512_or_pd(
            self.dq._mm512_and_pd(sign, bit),
            self.dq._mm512_andnot_pd(bit, magnitude),
        )
    }
    #[inline(always)]
    fn lt(self, a: __m512d, b: __m512d) -> __mmask8 {
        self.f._mm512_cmp_pd_mask::<_CMP_LT_OQ>(a, b)
    }
    #[inline(always)]
    fn gt(self, a: __m512d, b: __m512d) -> __mmask8 {
        self.f._mm512_cmp_pd_mask::<_CMP_GT_OQ>(a, b)
    }
    /// `a` where `m`, else +0.0.
    #[inline(always)]
    fn or_zero(self, m: __mmask8, a: __m512d) -> __m512d {
        self.f._mm512_maskz_mov_pd(m, a)
    }
    /// `a` where `m`, else `b`.
    #[inline(always)]
    fn select(self, m: __mmask8, a: __m512d, b: __m512d) -> __m512d {
        self.f._mm512_mask_blend_pd(m, b, a)
    }
    #[inline(always)]
    fn load(self, a: &[f64]) -> __m512d {
        let lanes: [f64; 8] = std::array::from_fn(|l| a[l]);
        cast(lanes)
    }
    /// `a[index[l]]` in lane l, by eight loads.
    #[inline(always)]
    fn lane_loads(self, a: &[f64], index: &[usize; 8]) -> __m512d {
        let lanes: [f64; 8] = std::array::from_fn(|l| a[index[l]]);
        cast(lanes)
    }
    /// `a[index[l]]` in lane l, where every index lies in `base..base + 8` and `a` reaches
    /// `base + 8`: one load and a permute by `offset` (index − base).
    #[inline(always)]
    fn window(self, a: &[f64], base: usize, offset: __m512i) -> __m512d {
        self.f
            ._mm512_permutexvar_pd(offset, self.load(&a[base..base + 8]))
    }
    /// Two rounds of permutes over four vectors: `[p(a, s0, b), p(a, s1, b), p(c, s0, d),
    /// p(c, s1, d)]` with a = p(in0, f0, in1), b = p(in2, f0, in3), c and d the same with f1
    /// (p a two-source permute). Both 4 × 8 transposes below are this with other indices.
    #[inline(always)]
    fn two_rounds(
        self,
        inputs: [__m512d; 4],
        first: [[i64; 8]; 2],
        second: [[i64; 8]; 2],
    ) -> [__m512d; 4] {
        let p = |a, i: [i64; 8], b| self.f._mm512_permutex2var_pd(a, index(i), b);
        let [i0, i1, i2, i3] = inputs;
        let (a, b) = (p(i0, first[0], i1), p(i2, first[0], i3));
        let (c, d) = (p(i0, first[1], i1), p(i2, first[1], i3));
        [
            p(a, second[0], b),
            p(a, second[1], b),
            p(c, second[0], d),
            p(c, second[1], d),
        ]
    }
    /// Eight entries' `[f64; 4]` rows (32 values, row by row) as four vectors of their columns:
    /// columns 0 and 1 of entries 0–3 (then of 4–7), then columns 2 and 3, then the halves
    /// joined.
    #[inline(always)]
    fn columns(self, rows: &[f64]) -> [__m512d; 4] {
        let two_rows: [__m512d; 4] = std::array::from_fn(|q| self.load(&rows[8 * q..]));
        self.two_rounds(
            two_rows,
            [[0, 4, 8, 12, 1, 5, 9, 13], [2, 6, 10, 14, 3, 7, 11, 15]],
            [[0, 1, 2, 3, 8, 9, 10, 11], [4, 5, 6, 7, 12, 13, 14, 15]],
        )
    }
    /// Four column vectors back into eight `[f64; 4]` rows (32 values, row by row): columns 0
    /// and 1 interleaved (and 2 and 3), then two rows to a vector.
    #[inline(always)]
    fn store_rows(self, columns: [__m512d; 4], rows: &mut [f64]) {
        let two_rows = self.two_rounds(
            columns,
            [[0, 8, 1, 9, 2, 10, 3, 11], [4, 12, 5, 13, 6, 14, 7, 15]],
            [[0, 1, 8, 9, 2, 3, 10, 11], [4, 5, 12, 13, 6, 7, 14, 15]],
        );
        for (q, v) in two_rows.into_iter().enumerate() {
            rows[8 * q..8 * q + 8].copy_from_slice(&cast::<__m512d, [f64; 8]>(v));
        }
    }
    /// Two column vectors into eight `[f64; 2]` rows (16 values, row by row).
    #[inline(always)]
    fn store_pairs(self, x: __m512d, y: __m512d, rows: &mut [f64]) {
        let lo = self
            .f
            ._mm512_permutex2var_pd(x, index([0, 8, 1, 9, 2, 10, 3, 11]), y);
        let hi = self
            .f
            ._mm512_permutex2var_pd(x, index([4, 12, 5, 13, 6, 14, 7, 15]), y);
        rows[..8].copy_from_slice(&cast::<__m512d, [f64; 8]>(lo));
        rows[8..16].copy_from_slice(&cast::<__m512d, [f64; 8]>(hi));
    }
}

/// A permute's index vector.
#[inline(always)]
fn index(lanes: [i64; 8]) -> __m512i {
    cast(lanes)
}

/// `kernel::entry_forces` on AVX-512 lanes, 8 entries at a time (the last `len % 8` go to
/// the compiler's loop); where the CPU lacks AVX-512, the compiler's widest lanes.
#[allow(clippy::too_many_arguments)]
pub(crate) fn entry_forces<const FRICTION: bool, const ROTATION: bool>(
    input: &KernelInput<'_>,
    neighbors: &[u32],
    owner: &[u32],
    owner_radius: &[f64],
    pair: &[[f64; 4]],
    n_grains: usize,
    history: &mut [f64],
    rows: &mut [[f64; 4]],
    force_rows: &mut [[f64; 2]],
) -> ContactStats {
    let Some(simd) = V4::try_new() else {
        return kernel::entry_forces_on_widest_lanes::<FRICTION, ROTATION>(
            input,
            neighbors,
            owner,
            owner_radius,
            pair,
            n_grains,
            history,
            rows,
            force_rows,
        );
    };
    let lanes = Lanes {
        f: simd.avx512f,
        dq: simd.avx512dq,
    };
    // A closure is pulp's `WithSimd`: it runs inlined into a function with the features on.
    pulp::Simd::vectorize(simd, || {
        chunks::<FRICTION, ROTATION>(
            lanes,
            input,
            neighbors,
            owner,
            owner_radius,
            pair,
            n_grains,
            history,
            rows,
            force_rows,
        )
    })
}

/// The loop itself, its outputs separate `&mut` arguments: as fields of one struct, the
/// compiler cannot tell that they do not alias the inputs and keeps every load after the
/// stores before it.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn chunks<const FRICTION: bool, const ROTATION: bool>(
    v: Lanes,
    input: &KernelInput<'_>,
    neighbors: &[u32],
    owner: &[u32],
    owner_radius: &[f64],
    pair: &[[f64; 4]],
    n_grains: usize,
    history: &mut [f64],
    rows: &mut [[f64; 4]],
    force_rows: &mut [[f64; 2]],
) -> ContactStats {
    let KernelInput {
        x,
        y,
        vx,
        vy,
        omega,
        law,
        period_x,
        dt,
        ..
    } = *input;
    let n = x.len();
    let len = neighbors.len();
    let whole = len / 8 * 8;
    if n == 0 || len == 0 {
        return ContactStats::default();
    }
    let (y, vx, vy) = (&y[..n], &vx[..n], &vy[..n]);
    let omega = if ROTATION { &omega[..n] } else { omega };
    let ContactLaw { kn, kt, mu, .. } = law;
    let (kn, kt_law, mu) = (v.splat(kn), v.splat(kt), v.splat(mu));
    let inv_kt = v.splat(if law.kt > 0.0 { 1.0 / law.kt } else { 0.0 });
    let (zero, one, dt) = (v.splat(0.0), v.splat(1.0), v.splat(dt));
    let length = period_x.unwrap_or(0.0);
    let (period, half) = (v.splat(length), v.splat(0.5 * length));
    let walls_from = v.f._mm512_set1_epi64(n_grains as i64);
    let last_disk = v.f._mm512_set1_epi64(n as i64 - 1);
    let (mut touching, mut touching_walls) = (0u32, 0u32);
    let mut max_overlap_bits = v.f._mm512_set1_epi64(0);
    let pair_flat: &[f64] = cast_slice(&pair[..whole]);
    let rows_flat: &mut [f64] = if ROTATION {
        cast_slice_mut(&mut rows[..whole])
    } else {
        &mut []
    };
    let pairs_flat: &mut [f64] = if ROTATION {
        &mut []
    } else {
        cast_slice_mut(&mut force_rows[..whole])
    };
    for c in (0..whole).step_by(8) {
        let own: [u32; 8] = std::array::from_fn(|l| owner[c + l]);
        let js: [usize; 8] = std::array::from_fn(|l| (neighbors[c + l] as usize).min(n - 1));
        // Entries are sorted by owner (`EntryArrays::prepare`), so own[7] is the largest; the
        // offsets come from one load and a widening, not from eight scalars.
        let base = own[0] as usize;
        let window = ((own[7] as usize).wrapping_sub(base) < 8 && base + 8 <= n).then(|| {
            v.f._mm512_sub_epi64(
                v.f._mm512_cvtepu32_epi64(cast::<[u32; 8], __m256i>(own)),
                v.f._mm512_set1_epi64(base as i64),
            )
        });
        let owner_value = |a: &[f64]| -> __m512d {
            match window {
                Some(offsets) => v.window(a, base, offsets),
                None => v.lane_loads(a, &own.map(|i| (i as usize).min(n - 1))),
            }
        };
        let mut dx = v.sub(owner_value(x), v.lane_loads(x, &js));
        if period_x.is_some() {
            let above = v.gt(dx, half);
            let below = v.lt(dx, v.neg(half));
            dx = v.select(
                above,
                v.sub(dx, period),
                v.select(below, v.add(dx, period), dx),
            );
        }
        let dy = v.sub(owner_value(y), v.lane_loads(y, &js));
        let r2 = v.add(v.mul(dx, dx), v.mul(dy, dy));
        let [rsum, reff, damp_n, damp_t] = v.columns(&pair_flat[4 * c..4 * c + 32]);
        let contact = v.lt(r2, v.mul(rsum, rsum));
        let dvx = v.sub(owner_value(vx), v.lane_loads(vx, &js));
        let dvy = v.sub(owner_value(vy), v.lane_loads(vy, &js));
        let ri = v.load(&owner_radius[c..c + 8]);
        // kernel::pair_force, operation for operation.
        let r = v.f._mm512_sqrt_pd(r2);
        let inv_r = v.mul(r, v.f._mm512_div_pd(one, r2));
        let (nx, ny) = (v.mul(dx, inv_r), v.mul(dy, inv_r));
        let overlap = v.sub(rsum, r);
        let rj = v.sub(rsum, ri);
        let sq = v.f._mm512_sqrt_pd(v.mul(overlap, reff));
        let vn = v.add(v.mul(dvx, nx), v.mul(dvy, ny));
        let bracket = v.sub(v.mul(kn, overlap), v.mul(damp_n, vn));
        let fn_per_sq = v.or_zero(v.gt(bracket, zero), bracket);
        let fn_mag = v.mul(sq, fn_per_sq);
        let (mut fx, mut fy, mut ft) = (v.mul(fn_mag, nx), v.mul(fn_mag, ny), zero);
        if FRICTION {
            let wsum = if ROTATION {
                let wi = owner_value(omega);
                let wj = v.lane_loads(omega, &js);
                v.add(v.mul(ri, wi), v.mul(rj, wj))
            } else {
                zero
            };
            let vt = v.sub(v.sub(v.mul(dvy, nx), v.mul(dvx, ny)), wsum);
            // ContactLaw::tangential_force, operation for operation.
            let spring = v.load(&history[c..c + 8]);
            let xi_t = v.add(spring, v.mul(vt, dt));
            let kt = v.mul(kt_law, sq);
            let gt = v.mul(damp_t, sq);
            let stick = v.neg(v.add(v.mul(kt, xi_t), v.mul(gt, vt)));
            let limit = v.mul(mu, v.mul(sq, fn_per_sq));
            let slip = v.gt(v.f._mm512_abs_pd(stick), limit);
            let slid = v.copysign(limit, stick);
            let reset = v.neg(v.mul(
                v.add(v.copysign(v.mul(mu, fn_per_sq), slid), v.mul(damp_t, vt)),
                inv_kt,
            ));
            ft = v.select(slip, slid, stick);
            let spring = v.or_zero(contact, v.select(slip, reset, xi_t));
            let lanes: [f64; 8] = cast(spring);
            history[c..c + 8].copy_from_slice(&lanes);
            fx = v.sub(fx, v.mul(ft, ny));
            fy = v.add(fy, v.mul(ft, nx));
        }
        let (fx, fy) = (v.or_zero(contact, fx), v.or_zero(contact, fy));
        if ROTATION {
            let ft = v.or_zero(contact, ft);
            // `kernel::entry_row`: [F_x, F_y, −R_i f_t, R_j f_t], R_j = (R_i + R_j) − R_i.
            let columns = [fx, fy, v.neg(v.mul(ri, ft)), v.mul(rj, ft)];
            v.store_rows(columns, &mut rows_flat[4 * c..4 * c + 32]);
        } else {
            v.store_pairs(fx, fy, &mut pairs_flat[2 * c..2 * c + 16]);
        }
        // j clamped as the compiler's loop clamps it (a list's j always is below n).
        let js_v = v.f._mm512_min_epu64(
            v.f._mm512_cvtepu32_epi64(cast::<[u32; 8], __m256i>(std::array::from_fn(|l| {
                neighbors[c + l]
            }))),
            last_disk,
        );
        let walls = v.f._mm512_cmpge_epu64_mask(js_v, walls_from);
        touching += u32::from(contact).count_ones();
        touching_walls += u32::from(contact & walls).count_ones();
        let overlap_bits = v.f._mm512_castpd_si512(v.or_zero(contact, overlap));
        max_overlap_bits = v.f._mm512_max_epi64(max_overlap_bits, overlap_bits);
    }
    let head = ContactStats {
        grain_grain: (touching - touching_walls) as usize,
        grain_wall: touching_walls as usize,
        max_overlap: f64::from_bits(v.f._mm512_reduce_max_epi64(max_overlap_bits) as u64),
    };
    let tail = kernel::entry_forces::<FRICTION, ROTATION>(
        input,
        &neighbors[whole..],
        &owner[whole..],
        &owner_radius[whole..],
        &pair[whole..],
        n_grains,
        if FRICTION {
            &mut history[whole..]
        } else {
            history
        },
        if ROTATION { &mut rows[whole..] } else { rows },
        if ROTATION {
            force_rows
        } else {
            &mut force_rows[whole..]
        },
    );
    head.merge(tail)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contact::kernel;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// 300 disks (the last 40 wall particles) on a periodic strip, close enough that about
    /// 40% of the entries touch, each grain's neighbours among the next 11 disks, with random
    /// velocities and spins.
    /// x, y, v_x, v_y, ω and R of the disks; each entry's owner, neighbour and pair row.
    type RandomList = (Vec<Vec<f64>>, Vec<u32>, Vec<u32>, Vec<[f64; 4]>);

    fn random_input(rng: &mut ChaCha8Rng) -> RandomList {
        let (n, n_grains) = (300, 260);
        let disk = |rng: &mut ChaCha8Rng, range: f64| -> Vec<f64> {
            (0..n).map(|_| rng.gen_range(-range..range)).collect()
        };
        let x: Vec<f64> = (0..n)
            .map(|i| (i as f64 * 0.2) % 20.0 + rng.gen_range(0.0..0.1))
            .collect();
        let y = disk(rng, 0.6);
        let (vx, vy, omega) = (disk(rng, 1.0), disk(rng, 1.0), disk(rng, 3.0));
        let radius: Vec<f64> = (0..n).map(|_| rng.gen_range(0.4..0.7)).collect();
        let (mut owner, mut neighbors, mut pair) = (vec![], vec![], vec![]);
        for i in 0..n_grains {
            // Many grains own no entry, so that 8 entries may span 8 grains or more.
            let count = if rng.gen_bool(0.4) {
                0
            } else {
                rng.gen_range(1..6)
            };
            let mut js: Vec<u32> = (0..count)
                .map(|_| rng.gen_range(i + 1..(i + 12).min(n)) as u32)
                .collect();
            js.sort_unstable();
            js.dedup();
            for j in js {
                let rsum = radius[i] + radius[j as usize];
                let reff = radius[i] * radius[j as usize] / rsum;
                owner.push(i as u32);
                neighbors.push(j);
                pair.push([rsum, reff, 25.0, 25.0]);
            }
        }
        (vec![x, y, vx, vy, omega, radius], owner, neighbors, pair)
    }

    /// Every output of the written-out loop (forces, torque rows, springs, stats) equals the
    /// compiler's loop's bit for bit, for each combination of friction and rotation, with and
    /// without the periodic wrap, on lists whose length is no multiple of 8. On a CPU without
    /// AVX-512 the loop does not run and there is nothing to compare.
    #[test]
    fn the_written_out_loop_equals_the_compilers_bit_for_bit() {
        if V4::try_new().is_none() {
            // Not a pass: nothing was compared (cargo test shows this with --nocapture; the
            // kernels' bit-identity test in sim/tests/kernels.rs then runs this variant as the
            // compiler's lanes).
            eprintln!(
                "SKIPPED: this CPU lacks AVX-512 F/DQ (pulp's x86-v4): the written-out loop was \
                 not compared"
            );
            return;
        }
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let mut wall_contacts = 0;
        for round in 0..6 {
            let (disks, mut owner, mut neighbors, mut pair) = random_input(&mut rng);
            if owner.len() % 8 == 0 {
                // A tail for the compiler's loop.
                owner.pop();
                neighbors.pop();
                pair.pop();
            }
            let spans_8: Vec<bool> = owner
                .chunks_exact(8)
                .map(|c| c[7] - c[0] >= 8 || c[0] as usize + 8 > 300)
                .collect();
            assert!(
                spans_8.contains(&true) && spans_8.contains(&false),
                "round {round}: both ways of loading the owners"
            );
            let owner_radius: Vec<f64> = owner.iter().map(|&i| disks[5][i as usize]).collect();
            let springs: Vec<f64> = (0..owner.len())
                .map(|_| rng.gen_range(-0.02..0.02))
                .collect();
            let input = KernelInput {
                x: &disks[0],
                y: &disks[1],
                vx: &disks[2],
                vy: &disks[3],
                omega: &disks[4],
                radius: &disks[5],
                inv_mass: &[],
                law: ContactLaw {
                    kn: 2e5,
                    kt: 2.0 * 2e5 / 7.0,
                    gamma_n: 50.0,
                    gamma_t: 50.0,
                    mu: 0.3,
                },
                period_x: (round % 2 == 0).then_some(20.0),
                dt: 1e-4,
            };
            let len = owner.len();
            macro_rules! compare {
                ($friction:literal, $rotation:literal) => {{
                    let mut outputs = Vec::new();
                    for written_out in [false, true] {
                        let mut history = if $friction { springs.clone() } else { vec![] };
                        let mut rows = vec![[0.0; 4]; if $rotation { len } else { 0 }];
                        let mut force_rows = vec![[0.0; 2]; if $rotation { 0 } else { len }];
                        let args = (&neighbors[..], &owner[..], &owner_radius[..], &pair[..]);
                        let stats = if written_out {
                            entry_forces::<$friction, $rotation>(
                                &input, args.0, args.1, args.2, args.3, 260, &mut history,
                                &mut rows, &mut force_rows,
                            )
                        } else {
                            kernel::entry_forces::<$friction, $rotation>(
                                &input, args.0, args.1, args.2, args.3, 260, &mut history,
                                &mut rows, &mut force_rows,
                            )
                        };
                        let bits: Vec<u64> = rows
                            .iter()
                            .flatten()
                            .chain(force_rows.iter().flatten())
                            .chain(&history)
                            .map(|v| v.to_bits())
                            .collect();
                        outputs.push((bits, stats));
                    }
                    assert_eq!(outputs[0], outputs[1], "round {round}, {}", stringify!($friction $rotation));
                    outputs[0].1
                }};
            }
            let stats = compare!(true, true);
            assert!(stats.grain_grain > len / 5, "round {round}: {stats:?}");
            wall_contacts += stats.grain_wall;
            compare!(true, false);
            compare!(false, false);
        }
        assert!(
            wall_contacts > 5,
            "{wall_contacts} contacts with wall particles"
        );
    }
}
