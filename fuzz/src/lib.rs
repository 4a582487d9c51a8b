//! The one tracker type the fuzz targets (`fuzz_targets/`) drive, and its
//! set-up and step, compiled here once for f32 and f64 instead of in every
//! target that steps a tracker: the targets are sanitizer-instrumented
//! binaries, and each copy of the filter's code a target instantiated cost
//! two to four minutes of compilation in the test command's unoptimised
//! smoke build.

use lumped::{Config, DhChain, Diagnostics, Frame, Real, Scene, SetupError, StepError, Tracker};
use rand_xoshiro::Xoshiro256PlusPlus;

/// Small capacities keep each input's work bounded: 16 particles and 16
/// state dimensions (every sample scene in every mode; a larger state is
/// refused at set-up, which the targets take like any refusal).
pub type Small<T> = Tracker<T, DhChain<T>, 16, 16>;

/// The random source of every target.
pub type Rng = Xoshiro256PlusPlus;

/// Set-up and step of [`Small`], implemented (and so compiled) in this crate
/// for f32 and f64 alone.
pub trait Fuzzed: Real {
    fn set_up(scene: Scene<Self, DhChain<Self>>, config: Config<Self>, particles: usize, rng: &mut Rng) -> Result<Small<Self>, SetupError>;
    fn step(t: &mut Small<Self>, frame: &Frame<'_, Self>, rng: &mut Rng) -> Result<Diagnostics<Self>, StepError>;
}

macro_rules! fuzzed {
    ($t:ty) => {
        impl Fuzzed for $t {
            #[inline(never)]
            fn set_up(scene: Scene<$t, DhChain<$t>>, config: Config<$t>, particles: usize, rng: &mut Rng) -> Result<Small<$t>, SetupError> {
                Small::with_particles(scene, config, particles, rng)
            }
            #[inline(never)]
            fn step(t: &mut Small<$t>, frame: &Frame<'_, $t>, rng: &mut Rng) -> Result<Diagnostics<$t>, StepError> {
                t.step(frame, rng)
            }
        }
    };
}
fuzzed!(f32);
fuzzed!(f64);
