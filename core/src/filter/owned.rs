//! One frame of input, owned, in fixed capacity: what every reader of
//! frames fills (the blob decoder, the C ABI, the replay of a sequence, the
//! Python binding) before a step borrows it as a [`Frame`].
//!
//! Its capacities are the tracker's own limits
//! ([`MAX_READINGS`](super::MAX_READINGS) readings,
//! [`MAX_CAMERAS`] cameras, [`MAX_DETECTIONS`] detections of each kind per
//! camera), so filling it fails exactly where a step would refuse the frame,
//! with the same [`StepError`]; a list is never cut short.

use super::config::PerReading;
use super::types::{CameraObservations, Frame, KeypointDetection, StepError, MAX_DETECTIONS};
use crate::camera::MAX_CAMERAS;
use heapless::Vec;

/// One camera's detections, owned.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraDetections<T> {
    /// Point detections `[u, v]`.
    pub points: Vec<[T; 2], MAX_DETECTIONS>,
    /// Hough lines `[rho, phi]`.
    pub edges: Vec<[T; 2], MAX_DETECTIONS>,
    /// Labelled keypoints.
    pub keypoints: Vec<KeypointDetection<T>, MAX_DETECTIONS>,
}

impl<T> Default for CameraDetections<T> {
    fn default() -> Self {
        Self { points: Vec::new(), edges: Vec::new(), keypoints: Vec::new() }
    }
}

impl<T> CameraDetections<T> {
    /// The lists as a step borrows them.
    pub fn observations(&self) -> CameraObservations<'_, T> {
        CameraObservations { points: &self.points, edges: &self.edges, keypoints: &self.keypoints }
    }
}

/// A frame's readings, detections and time, owned; see the module.
#[derive(Debug, Clone, PartialEq)]
pub struct OwnedFrame<T> {
    /// The tool's readings (jaw last).
    pub joints: PerReading<T>,
    /// The camera arm's readings (empty for a stationary camera).
    pub camera_joints: PerReading<T>,
    /// Detections per camera, in rig order.
    pub cameras: Vec<CameraDetections<T>, MAX_CAMERAS>,
    /// See [`Frame::time`].
    pub time: Option<f64>,
}

impl<T> Default for OwnedFrame<T> {
    fn default() -> Self {
        Self { joints: Vec::new(), camera_joints: Vec::new(), cameras: Vec::new(), time: None }
    }
}

/// Copies `items` into `out`, or `err` if they do not fit.
fn fill<T, const C: usize>(out: &mut Vec<T, C>, items: impl IntoIterator<Item = T>, err: StepError) -> Result<(), StepError> {
    for x in items {
        out.push(x).map_err(|_| err)?;
    }
    Ok(())
}

impl<T: Copy> OwnedFrame<T> {
    /// A frame with readings and time, no camera lists yet.
    /// [`StepError::WrongReadingCount`] (or `WrongCameraReadingCount`) for
    /// more than [`MAX_READINGS`](super::MAX_READINGS) readings: no robot
    /// has that many.
    pub fn new(
        joints: impl IntoIterator<Item = T>,
        camera_joints: impl IntoIterator<Item = T>,
        time: Option<f64>,
    ) -> Result<Self, StepError> {
        let mut f = Self { time, ..Self::default() };
        fill(&mut f.joints, joints, StepError::WrongReadingCount)?;
        fill(&mut f.camera_joints, camera_joints, StepError::WrongCameraReadingCount)?;
        Ok(f)
    }

    /// Appends the next camera's detections: [`StepError::TooManyCameras`]
    /// past [`MAX_CAMERAS`], [`StepError::TooManyDetections`] past
    /// [`MAX_DETECTIONS`] of one kind. On an error the frame is unchanged.
    pub fn add_camera(
        &mut self,
        points: impl IntoIterator<Item = [T; 2]>,
        edges: impl IntoIterator<Item = [T; 2]>,
        keypoints: impl IntoIterator<Item = KeypointDetection<T>>,
    ) -> Result<(), StepError> {
        let mut c = CameraDetections::default();
        fill(&mut c.points, points, StepError::TooManyDetections)?;
        fill(&mut c.edges, edges, StepError::TooManyDetections)?;
        fill(&mut c.keypoints, keypoints, StepError::TooManyDetections)?;
        self.cameras.push(c).map_err(|_| StepError::TooManyCameras)
    }

    /// Each camera's lists as a [`Frame`] borrows them (for a caller that
    /// builds its own `Frame`, e.g. with fewer cameras).
    pub fn observations(&self) -> Vec<CameraObservations<'_, T>, MAX_CAMERAS> {
        crate::bounded::collect(self.cameras.iter().map(CameraDetections::observations))
    }

    /// Calls `f` with the frame as a step borrows it:
    /// `frame.with(|f| tracker.step(f, &mut rng))`.
    pub fn with<R>(&self, f: impl FnOnce(&Frame<'_, T>) -> R) -> R {
        let obs = self.observations();
        f(&Frame { joints: &self.joints, camera_joints: &self.camera_joints, cameras: &obs, time: self.time })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::filter::MAX_READINGS;

    #[test]
    fn overflow_gives_the_steps_error_and_leaves_the_frame() {
        let q = [0.0f64; MAX_READINGS + 1];
        assert_eq!(OwnedFrame::new(q, [], None).unwrap_err(), StepError::WrongReadingCount);
        assert_eq!(OwnedFrame::new([0.0], q, None).unwrap_err(), StepError::WrongCameraReadingCount);
        let mut f = OwnedFrame::new([0.1, 0.2], [], Some(3.0)).unwrap();
        let many = [[1.0, 2.0]; MAX_DETECTIONS + 1];
        assert_eq!(f.add_camera([], many, []).unwrap_err(), StepError::TooManyDetections);
        assert!(f.cameras.is_empty());
        for _ in 0..MAX_CAMERAS {
            f.add_camera([[1.0, 2.0]], [], []).unwrap();
        }
        assert_eq!(f.add_camera([], [], []).unwrap_err(), StepError::TooManyCameras);
        f.with(|fr| {
            assert_eq!((fr.joints, fr.cameras.len(), fr.time), (&[0.1, 0.2][..], MAX_CAMERAS, Some(3.0)));
            assert_eq!(fr.cameras[3].points, &[[1.0, 2.0]]);
        });
    }
}
