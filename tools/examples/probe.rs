use lumped::kinematics::Kinematics;
use lumped::lumped::lumped_error_from_truth;
use lumped::se3::pose_from_rows;
use lumped::se3::vector_from_pose;
use lumped::{DhChain, Mode, Tracker};
use lumped_tools::format::Sequence;
use rand_core::SeedableRng;
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let seq = Sequence::load(std::path::Path::new(&a[1])).unwrap();
    let est: Vec<serde_json::Value> = std::fs::read_to_string(&a[2]).unwrap().lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    let scene = seq.scene::<f64>().unwrap();
    let cfg = seq.config::<f64>(Mode::LumpedJoints).unwrap();
    let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(0);
    let t = Box::new(Tracker::<f64, DhChain<f64>, 16, 12>::new(scene.clone(), cfg, &mut rng).unwrap());
    let n_b = scene.n_b;
    for i in (90..140).step_by(7) {
        let f = &seq.frames[i];
        let tr = f.truth.as_ref().unwrap();
        let q = tr.joints.as_ref().unwrap();
        let tl = tr.lumped.unwrap();
        let te: Vec<f64> = (n_b..q.len()).map(|j| q[j] - f.joints[j]).collect();
        let pts: Vec<Vec<[f64;2]>> = f.points.clone();
        let obs: Vec<_> = (0..2).map(|c| lumped::CameraObservations { points: &pts[c], edges: unsafe_static(&f.edges[c]), keypoints: &[] }).collect();
        let fr = lumped::Frame { joints: &f.joints, camera_joints: &f.camera_joints, cameras: &obs };
        let el: Vec<f64> = est[i]["lumped"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
        let ee: Vec<f64> = est[i]["joint_errors"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
        let el6 = [el[0], el[1], el[2], el[3], el[4], el[5]];
        let lt = t.log_likelihood_of(&fr, &tl, &te).unwrap();
        let le = t.log_likelihood_of(&fr, &el6, &ee).unwrap();
        println!("frame {i}: loglik truth {lt:.3} estimate {le:.3}");
        let _ = (lumped_error_from_truth::<f64>, pose_from_rows::<f64>, vector_from_pose::<f64>, scene.robot.joint_count());
    }
}
fn unsafe_static(v: &Vec<[f64; 2]>) -> &[[f64; 2]] { v }
