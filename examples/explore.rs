use tactile_grasp::model::*;
fn main() {
    let path = std::env::args().nth(1).unwrap();
    let hand = HandModel::load(&path).unwrap();
    for w in &hand.warnings { eprintln!("warning: {w}"); }
    println!("{}: {} bodies, {} joints, mass {:.4}", hand.name, hand.bodies.len(), hand.num_joints(), hand.total_mass());
    let kin = Kinematics::new(&hand);
    let args: Vec<f64> = std::env::args().skip(2).map(|s| s.parse().unwrap()).collect();
    let mut q = hand.poses["open"].clone();
    for (i, v) in args.iter().enumerate() { q[i] = *v; }
    let poses = kin.poses(q.as_slice());
    for p in &hand.pads {
        let pp = poses.bodies[p.body] * p.pose_in_body;
        println!("pad {:8} at {:?} normal {:?}", p.name, pp.translation.vector.as_slice(), (pp.rotation * nalgebra::Vector3::z()).as_slice());
    }
    for (j, jn) in hand.joints.iter().enumerate() { print!("{}={:.3} ", jn.name, q[j]); }
    println!();
}
