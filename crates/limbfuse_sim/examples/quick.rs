use limbfuse::LimbFuseConfig;
use limbfuse::fusion::{FusionMethod, LimbTracker};
use limbfuse::joint_filter::*;
use limbfuse_sim::{SimConfig, eval::evaluate, simulate};
fn main() {
    let seed: u64 = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(1);
    let mut c = SimConfig {
        seed,
        ..SimConfig::default()
    };
    if let Some(d) = std::env::args().nth(2).and_then(|s| s.parse().ok()) {
        c.subject.distance_m = d;
    }
    if let Some(f) = std::env::args().nth(3).and_then(|s| s.parse().ok()) {
        c.facing = limbfuse_sim::body::Facing::Constant(f);
    }
    if std::env::var("NOMIS").is_ok() {
        c.imu.misalignment_deg = 0.0;
    }
    if std::env::var("NOWANDER").is_ok() {
        c.kinect.wander.shoulder = 0.0;
        c.kinect.wander.elbow = 0.0;
        c.kinect.wander.wrist = 0.0;
        c.kinect.wander.torso = 0.0;
        c.kinect.wander.hand = 0.0;
    }
    let s = simulate(&c);
    let mut cfg = LimbFuseConfig::default();
    match std::env::var("JF").as_deref() {
        Ok("pass") => cfg.joint_filter = JointFilterConfig::Passthrough,
        Ok("lp12") => {
            cfg.joint_filter = JointFilterConfig::LowPass(LowPassConfig {
                cutoff_hz: 12.0,
                ..Default::default()
            })
        }
        Ok("euro") => cfg.joint_filter = JointFilterConfig::OneEuro(OneEuroConfig::default()),
        Ok("holt") => cfg.joint_filter = JointFilterConfig::Holt(HoltConfig::default()),
        _ => {}
    }
    if let Ok(v) = std::env::var("HT") {
        cfg.fusion.heading_tau_s = v.parse().unwrap();
    }
    if let Ok(v) = std::env::var("AT") {
        cfg.fusion.axis_tau_s = v.parse().unwrap();
    }
    if std::env::var("NOGATE").is_ok() {
        cfg.facing.max_std_dev_deg = 90.0;
    }
    for m in limbfuse::fusion::FusionMethod::ALL {
        let r = evaluate(&s, m, &cfg);
        println!(
            "{:18} elbow {:.4} ± {:.4}  wrist {:.4} ± {:.4}",
            r.method.name(),
            r.elbow.mean_m,
            r.elbow.std_m,
            r.wrist.mean_m,
            r.wrist.std_m
        );
    }
    diag(&s, &cfg, FusionMethod::Limbfuse);
    diag(&s, &cfg, FusionMethod::Kalkbrenner);
    diag(&s, &cfg, FusionMethod::ImuOnly);
    let mut t = LimbTracker::new(FusionMethod::Compensated, &cfg, &s.placements);
    let (mut n, mut ok) = (0, 0);
    for e in &s.events {
        t.process(e);
        if let limbfuse::SensorEvent::Skeleton(_) = e {
            n += 1;
            if t.facing().is_reliable() {
                ok += 1;
            }
        }
    }
    println!("gate reliable {ok}/{n}");
}
#[allow(dead_code)]
pub fn diag(s: &limbfuse_sim::SimSession, cfg: &LimbFuseConfig, m: FusionMethod) {
    let mut t = LimbTracker::new(m, cfg, &s.placements);
    let mut k = 0;
    let (mut sh, mut du, mut df, mut lu, mut n) = (0.0, 0.0, 0.0, 0.0, 0.0);
    let mut per_move = [[0.0f64; 3]; 4];
    for e in &s.events {
        t.process(e);
        if let limbfuse::SensorEvent::Skeleton(_) = e {
            let tr = &s.truth[k];
            k += 1;
            let Some(seq) = tr.sequence else { continue };
            for side in [limbfuse::Side::Left, limbfuse::Side::Right] {
                let p = t.arm(side).unwrap();
                let a = &tr.arms[side as usize];
                sh += p.shoulder.as_dvec3().distance(a.shoulder);
                let ue = (p.elbow - p.shoulder).as_dvec3().normalize();
                let ut = (a.elbow - a.shoulder).normalize();
                let fe = (p.wrist - p.elbow).as_dvec3().normalize();
                let ft = (a.wrist - a.elbow).normalize();
                du += ue.angle_between(ut).to_degrees();
                df += fe.angle_between(ft).to_degrees();
                lu += ((p.elbow - p.shoulder).length() as f64 - 0.30).abs();
                n += 1.0;
                let mv = seq / 5;
                per_move[mv][0] += p.elbow.as_dvec3().distance(a.elbow);
                per_move[mv][1] += p.wrist.as_dvec3().distance(a.wrist);
                per_move[mv][2] += 1.0;
            }
        }
    }
    println!(
        "{}: shoulder {:.4} m, upper dir {:.2}°, fore dir {:.2}°, |len err| {:.4}",
        m.name(),
        sh / n,
        du / n,
        df / n,
        lu / n
    );
    for (i, pm) in per_move.iter().enumerate() {
        println!(
            "  move {i}: elbow {:.4} wrist {:.4}",
            pm[0] / pm[2],
            pm[1] / pm[2]
        );
    }
}
