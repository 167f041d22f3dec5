use shakebench::plant::*;
use shakebench::scene::load_scene;
fn main() {
    let sets: Vec<(String,String)> = vec![("base_damping_ns_per_m".into(),"0".into()),("leakage_m3_per_s_per_n".into(),"0".into())];
    let (p,_) = load_scene("jhu","bare",&sets).unwrap();
    for (pre, fixed) in [(0.0, 0usize), (5000.0, 1), (5000.0, 0)] {
        let mut t = Twin::new(&p,&TwinInit{fidelity:Fidelity::Linear,seed:1,fixed_leading:fixed}).unwrap();
        t.preload_actuator(pre);
        if pre == 0.0 { t.set_external_force(0, 1e5); }
        let mut st = TrueState::default();
        for k in 0..4000 {
            t.truth(&mut st);
            if k % 400 == 0 { println!("fixed {fixed} k {k} xa {:.3e} xb {:.3e} F {:.3e} E {:.4e}", st.actuator_displacement_m, st.base_displacement_m, st.hydraulics.force_n, t.energy()); }
            if k == 1 { t.set_external_force(0, 0.0); }
            t.apply_command(0.0); t.advance();
        }
    }
}
