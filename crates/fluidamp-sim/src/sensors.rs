//! Sensor models: seeded Gaussian noise, then quantisation, per channel.

use rand::RngCore;
use rand_distr::{Distribution, StandardNormal};

/// The noise stream: xoshiro256++ seeded by SplitMix64, the generator and
/// seeding of rand's `SmallRng` on 64-bit targets, here on every target
/// (`SmallRng` is xoshiro128++ where pointers are 32 bits wide, as on
/// wasm32: the browser workbench draws the same noise as the native runs).
#[derive(Debug, Clone)]
pub struct Noise {
    s: [u64; 4],
}

impl Noise {
    pub fn seed_from_u64(mut state: u64) -> Self {
        const PHI: u64 = 0x9e37_79b9_7f4a_7c15;
        let mut s = [0; 4];
        for v in s.iter_mut() {
            state = state.wrapping_add(PHI);
            let mut z = state;
            z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
            *v = z ^ (z >> 31);
        }
        Self { s }
    }
}

impl RngCore for Noise {
    #[inline]
    fn next_u32(&mut self) -> u32 {
        (self.next_u64() >> 32) as u32
    }

    #[inline]
    fn next_u64(&mut self) -> u64 {
        let s = &mut self.s;
        let res = s[0].wrapping_add(s[3]).rotate_left(23).wrapping_add(s[0]);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        res
    }

    fn fill_bytes(&mut self, dst: &mut [u8]) {
        for chunk in dst.chunks_mut(8) {
            let b = self.next_u64().to_le_bytes();
            chunk.copy_from_slice(&b[..chunk.len()]);
        }
    }
}

/// One measured channel.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Channel {
    /// Standard deviation of additive white noise [channel unit].
    pub noise_std: f64,
    /// Quantisation step [channel unit] (0: none). Encoders: counts.
    pub quantum: f64,
}

impl Channel {
    fn read(&self, truth: f64, rng: &mut Noise) -> f64 {
        let mut y = truth;
        if self.noise_std > 0.0 {
            let n: f64 = StandardNormal.sample(rng);
            y += self.noise_std * n;
        }
        if self.quantum > 0.0 {
            y = (y / self.quantum).round() * self.quantum;
        }
        y
    }
}

/// The rig's sensors: encoder, two load cells, chamber and supply pressure transducers.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Sensors {
    pub x_p: Channel,
    pub f_a: Channel,
    pub f_h: Channel,
    pub pressure: Channel,
    /// Where set, the actuator force is not read from a load cell but
    /// computed from the two measured chamber pressures (eq. 11), as on the
    /// paper's pneumatic rig; the `f_a` channel is then unused.
    pub f_a_from_pressures: Option<PressureForce>,
}

/// F_a = p1 A1 − p2 A2 − p_atm (A1 − A2) from measured absolute pressures (eq. 11).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PressureForce {
    /// Cap and rod-side areas [m²].
    pub a1: f64,
    pub a2: f64,
    /// Atmospheric pressure on the rod area [Pa abs].
    pub p_atm: f64,
}

/// Sensors with their random stream.
#[derive(Debug, Clone)]
pub struct SensorBank {
    pub cfg: Sensors,
    rng: Noise,
}

impl SensorBank {
    /// Deterministic for a given seed.
    pub fn new(cfg: Sensors, seed: u64) -> Self {
        Self { cfg, rng: Noise::seed_from_u64(seed) }
    }

    /// Reads all channels from true values.
    pub fn read(&mut self, x_p: f64, f_a: f64, f_h: f64, p1: f64, p2: f64, p_s: f64) -> fluidamp_core::actuator::Sensed {
        let c = self.cfg;
        let mut s = fluidamp_core::actuator::Sensed {
            x_p: c.x_p.read(x_p, &mut self.rng),
            // The load-cell channel draws no noise where F_a comes from the pressures.
            f_a: if c.f_a_from_pressures.is_some() { f_a } else { c.f_a.read(f_a, &mut self.rng) },
            f_h: c.f_h.read(f_h, &mut self.rng),
            p1: c.pressure.read(p1, &mut self.rng),
            p2: c.pressure.read(p2, &mut self.rng),
            p_s: c.pressure.read(p_s, &mut self.rng),
        };
        if let Some(pf) = c.f_a_from_pressures {
            // The pressure transducers' noise enters F_a amplified by the areas.
            s.f_a = s.p1 * pf.a1 - s.p2 * pf.a2 - pf.p_atm * (pf.a1 - pf.a2);
        }
        s
    }
}

#[cfg(test)]
mod tests {
    #[cfg(target_pointer_width = "64")]
    #[test]
    fn noise_is_small_rng_of_64_bit_targets() {
        use rand::{RngCore, SeedableRng};
        for seed in [0u64, 1, 42, u64::MAX] {
            let (mut a, mut b) = (super::Noise::seed_from_u64(seed), rand::rngs::SmallRng::seed_from_u64(seed));
            for _ in 0..1000 {
                assert_eq!(a.next_u64(), b.next_u64());
            }
        }
    }

    use super::*;

    #[test]
    fn same_seed_same_readings_and_quantised() {
        let cfg = Sensors { x_p: Channel { noise_std: 0.0, quantum: 1e-6 }, f_a: Channel { noise_std: 1.0, quantum: 0.0 }, ..Default::default() };
        let mut a = SensorBank::new(cfg, 7);
        let mut b = SensorBank::new(cfg, 7);
        for _ in 0..10 {
            let (ra, rb) = (a.read(0.0123456789, 100.0, 0.0, 0.0, 0.0, 0.0), b.read(0.0123456789, 100.0, 0.0, 0.0, 0.0, 0.0));
            assert_eq!(ra.f_a, rb.f_a);
            assert!((ra.x_p - 0.012346).abs() < 1e-12);
        }
    }

    #[test]
    fn force_from_pressures_is_eq11_of_the_measured_pressures() {
        let pf = PressureForce { a1: 8e-4, a2: 7e-4, p_atm: 1e5 };
        let cfg = Sensors { f_a: Channel { noise_std: 100.0, quantum: 0.0 }, f_a_from_pressures: Some(pf), ..Default::default() };
        let s = SensorBank::new(cfg, 3).read(0.0, 999.0, 0.0, 4e5, 3e5, 6e5);
        assert!((s.f_a - (4e5 * 8e-4 - 3e5 * 7e-4 - 1e5 * 1e-4)).abs() < 1e-9, "{}", s.f_a);
    }
}
