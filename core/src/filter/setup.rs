//! Setting a tracker up: in place in caller memory ([`Tracker::init_in`],
//! for firmware and the C ABI's caller-memory handles), by value, or on the
//! heap ([`HeapTracker::on_heap`]); and drawing its particles from the
//! initial distribution (eq:pf_joint_motion_model,
//! eq:lumped_error_prediction), again after the tool was lost.

use super::layout::Layout;
use super::storage::{Fixed, Particle, Particles};
#[cfg(feature = "alloc")]
use super::storage::Heap;
#[cfg(feature = "alloc")]
use super::HeapTracker;
use super::frame::Model;
use super::lanes::{self, Block};
use super::types::{Estimate, Scene, SetupError};
use super::{Config, Tracker, TrackerIn};
use crate::kinematics::Kinematics;
use crate::rng::Stream;
use crate::Real;
use core::mem::MaybeUninit;
use core::ptr::addr_of_mut;
use heapless::Vec;
use rand_core::Rng;

/// The estimate before the first draw: all zero.
fn empty_estimate<T: Real, const S: usize>() -> Estimate<T, S> {
    let zero = T::zero();
    Estimate { lumped: [zero; 6], errors: [zero; S], error_count: 0, best_lumped: [zero; 6], best_errors: [zero; S] }
}

impl<T: Real, K: Kinematics<T> + Sync, const N: usize, const S: usize> Tracker<T, K, N, S> {
    const CAPACITY_OK: () = assert!(N > 0 && N <= 1 << 31, "1 <= N <= 2^31 particles");

    /// Sets up a tracker with all `N` particles and draws them from the
    /// initial distribution.
    pub fn new<R: Rng + ?Sized>(scene: Scene<T, K>, config: Config<T>, rng: &mut R) -> Result<Self, SetupError> {
        Self::with_particles(scene, config, N, rng)
    }

    /// As [`Tracker::new`] with `particles <= N` in use: one build (one
    /// capacity) serves every particle count a caller picks at run time.
    pub fn with_particles<R: Rng + ?Sized>(
        scene: Scene<T, K>,
        config: Config<T>,
        particles: usize,
        rng: &mut R,
    ) -> Result<Self, SetupError> {
        let mut slot = MaybeUninit::uninit();
        Self::init_in(&mut slot, scene, config, particles, rng)?;
        // SAFETY: `init_in` returned Ok, so it initialised `slot` in full.
        #[allow(unsafe_code)]
        Ok(unsafe { slot.assume_init() })
    }

    /// As [`Tracker::with_particles`], built where it will live: in `slot`
    /// (a `static`, a caller's buffer) rather than on the stack and then
    /// moved. A tracker is tens of kilobytes, and built by value it passes
    /// through the stack two or three times on its way, which on a Cortex-M
    /// costs more RAM than the tracker itself. On error `slot` is left as
    /// it was (nothing is written before the scene and settings pass).
    #[allow(unsafe_code)]
    pub fn init_in<'a, R: Rng + ?Sized>(
        slot: &'a mut MaybeUninit<Self>,
        scene: Scene<T, K>,
        config: Config<T>,
        particles: usize,
        rng: &mut R,
    ) -> Result<&'a mut Self, SetupError> {
        #[allow(clippy::let_unit_value)]
        let () = Self::CAPACITY_OK;
        if particles == 0 || particles > N {
            return Err(SetupError::ParticleCount);
        }
        let layout = Layout::check(&scene, &config, S)?;
        let zero = T::zero();
        let state = Particle { pose: [zero; 7], errors: [zero; S] };
        let p = slot.as_mut_ptr();
        // SAFETY: `p` points to memory for one `Self` (it comes from `slot`).
        // Each field is written once through a raw field pointer, the
        // particle arrays element by element, so no reference to
        // uninitialised memory is ever made and no array is built on the
        // stack; nothing can fail or unwind between the first write and
        // the last, so a half-written value is never observed or dropped.
        unsafe {
            addr_of_mut!((*p).n).write(particles);
            addr_of_mut!((*p).scene).write(scene);
            addr_of_mut!((*p).config).write(config);
            addr_of_mut!((*p).layout).write(layout);
            let store = addr_of_mut!((*p).particles);
            let states = addr_of_mut!((*store).states).cast::<Particle<T, S>>();
            let log_w = addr_of_mut!((*store).log_w).cast::<T>();
            let log_l = addr_of_mut!((*store).log_l).cast::<T>();
            let ancestor = addr_of_mut!((*store).ancestor).cast::<u32>();
            for i in 0..N {
                states.add(i).write(state);
                log_w.add(i).write(zero);
                log_l.add(i).write(zero);
                ancestor.add(i).write(0);
            }
            addr_of_mut!((*p).estimate).write(empty_estimate());
            addr_of_mut!((*p).fresh).write(true);
            addr_of_mut!((*p).lost_frames).write(0);
            addr_of_mut!((*p).fit_average).write(T::one());
            addr_of_mut!((*p).outlier_frames).write(0);
            addr_of_mut!((*p).own_frame_only).write(false);
            addr_of_mut!((*p).last_joints).write(Vec::new());
            addr_of_mut!((*p).last_camera_joints).write(Vec::new());
            addr_of_mut!((*p).last_time).write(None);
        }
        // SAFETY: every field of `*p` was written above.
        let t = unsafe { slot.assume_init_mut() };
        // Exhaustive on purpose: a new field stops this from compiling until
        // it is written above too.
        let Self {
            n: _,
            scene: _,
            config: _,
            layout: _,
            particles: Fixed { states: _, log_w: _, log_l: _, ancestor: _ },
            estimate: _,
            fresh: _,
            lost_frames: _,
            fit_average: _,
            outlier_frames: _,
            own_frame_only: _,
            last_joints: _,
            last_camera_joints: _,
            last_time: _,
        } = t;
        t.reinitialize(rng);
        Ok(t)
    }
}

#[cfg(feature = "alloc")]
impl<T: Real + Default, K: Kinematics<T> + Sync, const S: usize> HeapTracker<T, K, S> {
    /// The most particles a heap tracker takes (re-sampling marks slots in
    /// bit 31 of a `u32`).
    pub const MAX_PARTICLES: usize = 1 << 31;

    /// Sets up a tracker with `particles` particles on the heap and draws
    /// them from the initial distribution.
    pub fn on_heap<R: Rng + ?Sized>(
        scene: Scene<T, K>,
        config: Config<T>,
        particles: usize,
        rng: &mut R,
    ) -> Result<Self, SetupError> {
        if particles == 0 || particles > Self::MAX_PARTICLES {
            return Err(SetupError::ParticleCount);
        }
        let layout = Layout::check(&scene, &config, S)?;
        let mut t = Self {
            n: particles,
            scene,
            config,
            layout,
            particles: Heap::new(particles),
            estimate: empty_estimate(),
            fresh: true,
            lost_frames: 0,
            fit_average: T::one(),
            outlier_frames: 0,
            own_frame_only: false,
            last_joints: Vec::new(),
            last_camera_joints: Vec::new(),
            last_time: None,
        };
        t.reinitialize(rng);
        Ok(t)
    }
}

impl<T: Real, K: Kinematics<T> + Sync, P: Particles<T, S>, const S: usize> TrackerIn<T, K, P, S> {
    /// Draws fresh particles from the initial distribution (after the tool
    /// was lost, say). The scene and configuration stay.
    pub fn reinitialize<R: Rng + ?Sized>(&mut self, rng: &mut R) {
        let live = self.live();
        let st = Stream::new(rng);
        let m = Model { scene: &self.scene, config: &self.config, layout: self.layout };
        let parts = self.particles.parts();
        let mut at = 0;
        for chunk in parts.states[..live].chunks_mut(lanes::L) {
            let mut b = Block::load(chunk);
            m.draw_initial(st, at, &mut b);
            b.store(chunk);
            at += chunk.len();
        }
        for w in parts.log_w[..live].iter_mut() {
            *w = T::zero();
        }
        self.fresh = true;
        self.own_frame_only = false;
        self.lost_frames = 0;
        self.fit_average = T::one();
        self.compute_estimate();
    }
}
