//! Inverse kinematics for the simulator: the paper sets the PSM through
//! V-REP's inverse kinematics; here damped least squares on the chain's
//! serial joints, from the previous frame's solution so a smooth target
//! gives a smooth joint path. The truth of a frame is always the forward
//! kinematics of the joints found, so a target the arm cannot reach exactly
//! only changes the path, never the consistency of the data.

use lumped::kinematics::Kinematics;
use lumped::nalgebra::{Matrix6, Vector6};
use lumped::se3::so3_log;
use lumped::{DhChain, Pose};

/// Metres per radian in the pose residual: 1 mm weighs as 0.01 rad.
const POSITION_WEIGHT: f64 = 10.0;
/// Damping of the least-squares step.
const DAMPING: f64 = 1e-3;
/// Most iterations per solve.
const ITERATIONS: usize = 50;

/// The weighted residual of the end-effector pose at `q` against `target`.
fn residual(chain: &DhChain<f64>, q: &[f64], target: &Pose<f64>) -> Vector6<f64> {
    let p = chain.end_effector_pose(0, q);
    let dp = (target.translation.vector - p.translation.vector) * POSITION_WEIGHT;
    let dr = so3_log(&(target.rotation * p.rotation.inverse()));
    Vector6::new(dp.x, dp.y, dp.z, dr.x, dr.y, dr.z)
}

/// Joints (the first six readings of `q`, in place) that put the end
/// effector at `target`; other readings (a jaw) are left as they are.
/// Returns the final residual's norm.
pub fn solve(chain: &DhChain<f64>, q: &mut [f64], target: &Pose<f64>) -> f64 {
    let n = chain.joint_count().min(6);
    let mut r = residual(chain, q, target);
    for _ in 0..ITERATIONS {
        if r.norm() < 1e-10 {
            break;
        }
        // Jacobian by central differences: the chain is the one the filter
        // uses, checked against published forward kinematics elsewhere.
        let mut j = Matrix6::zeros();
        for k in 0..n {
            let h = 1e-6;
            let mut qp = q.to_vec();
            let mut qm = q.to_vec();
            qp[k] += h;
            qm[k] -= h;
            // d(residual)/dq = -d(pose)/dq.
            let col = (residual(chain, &qm, target) - residual(chain, &qp, target)) / (2.0 * h);
            j.set_column(k, &col);
        }
        let jjt = j * j.transpose() + Matrix6::identity() * (DAMPING * DAMPING);
        let Some(step) = jjt.lu().solve(&r) else { break };
        let dq = j.transpose() * step;
        let mut trial = q.to_vec();
        for k in 0..n {
            trial[k] += dq[k];
        }
        let rt = residual(chain, &trial, target);
        if rt.norm() >= r.norm() {
            break;
        }
        q[..n].copy_from_slice(&trial[..n]);
        r = rt;
    }
    r.norm()
}
