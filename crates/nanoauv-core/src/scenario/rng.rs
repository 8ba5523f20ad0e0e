//! Counter-based random streams.
//!
//! Every stochastic component of a run draws from its own ChaCha8 stream: the key is expanded
//! from the run seed (SplitMix64), the 64-bit stream id (nonce) names the component and the
//! trajectory. ChaCha is a counter-mode generator, so streams are independent and a run's draws
//! do not depend on thread count, batch order or on whether another component draws at all:
//! switching one sensor's noise off leaves the others' draws unchanged.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The components that draw random numbers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum Stream {
    /// Water current process noise.
    Current = 1,
    /// Model mismatch factors of the truth vehicle.
    Mismatch = 2,
    /// Inertial measurement unit.
    Imu = 3,
    /// Magnetometer.
    Magnetometer = 4,
    /// Pressure (depth) sensor.
    Depth = 5,
    /// USBL (RTT, TDOA and its internal AHRS).
    Usbl = 6,
}

#[inline]
fn splitmix64(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The random stream of component `stream` for run `seed` on the trajectory with id `trajectory_id`.
///
/// ```
/// use nanoauv_core::scenario::{stream_rng, Stream};
/// use rand::Rng;
/// let a: f64 = stream_rng(7, 1, Stream::Imu).random();
/// let b: f64 = stream_rng(7, 1, Stream::Imu).random();
/// assert_eq!(a, b);
/// ```
pub fn stream_rng(seed: u64, trajectory_id: u32, stream: Stream) -> ChaCha8Rng {
    let mut s = seed;
    let mut key = [0u8; 32];
    for chunk in key.chunks_mut(8) {
        chunk.copy_from_slice(&splitmix64(&mut s).to_le_bytes());
    }
    let mut rng = ChaCha8Rng::from_seed(key);
    rng.set_stream(((trajectory_id as u64) << 8) | stream as u64);
    rng
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;

    #[test]
    fn streams_differ_and_repeat() {
        let a: [u64; 4] = stream_rng(3, 0, Stream::Imu).random();
        let b: [u64; 4] = stream_rng(3, 0, Stream::Imu).random();
        let c: [u64; 4] = stream_rng(3, 0, Stream::Depth).random();
        let d: [u64; 4] = stream_rng(3, 1, Stream::Imu).random();
        let e: [u64; 4] = stream_rng(4, 0, Stream::Imu).random();
        assert_eq!(a, b);
        assert_ne!(a, c);
        assert_ne!(a, d);
        assert_ne!(a, e);
    }
}
