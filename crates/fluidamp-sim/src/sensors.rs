//! Sensor models: seeded Gaussian noise, then quantisation, per channel.

use rand::rngs::SmallRng;
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};

/// One measured channel.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Channel {
    /// Standard deviation of additive white noise [channel unit].
    pub noise_std: f64,
    /// Quantisation step [channel unit] (0: none). Encoders: counts.
    pub quantum: f64,
}

impl Channel {
    fn read(&self, truth: f64, rng: &mut SmallRng) -> f64 {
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
}

/// Sensors with their random stream.
#[derive(Debug, Clone)]
pub struct SensorBank {
    pub cfg: Sensors,
    rng: SmallRng,
}

impl SensorBank {
    /// Deterministic for a given seed.
    pub fn new(cfg: Sensors, seed: u64) -> Self {
        Self { cfg, rng: SmallRng::seed_from_u64(seed) }
    }

    /// Reads all channels from true values.
    pub fn read(&mut self, x_p: f64, f_a: f64, f_h: f64, p1: f64, p2: f64, p_s: f64) -> fluidamp_core::actuator::Sensed {
        let c = self.cfg;
        fluidamp_core::actuator::Sensed {
            x_p: c.x_p.read(x_p, &mut self.rng),
            f_a: c.f_a.read(f_a, &mut self.rng),
            f_h: c.f_h.read(f_h, &mut self.rng),
            p1: c.pressure.read(p1, &mut self.rng),
            p2: c.pressure.read(p2, &mut self.rng),
            p_s: c.pressure.read(p_s, &mut self.rng),
        }
    }
}

#[cfg(test)]
mod tests {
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
}
