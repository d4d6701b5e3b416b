//! Solves one MovingAI instance with ECBS and prints the stats (a development aid).
#![allow(clippy::print_stdout)]
use ecbs_serial::{Ecbs, EcbsConfig};
use mapf_core::{Budget, Solver};
use std::path::Path;
use std::time::Duration;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let inst =
        mapf_core::movingai::load_instance(Path::new(&args[1]), Path::new(&args[2]), args[3].parse().unwrap()).unwrap();
    let bypass = args.get(4).is_none_or(|s| s != "nobypass");
    let cap = std::env::var("MAPF_LL_CAP").ok().map(|s| s.parse().unwrap());
    let mut s = Ecbs::new(EcbsConfig {
        w: 2.0,
        bypass,
        ll_effort_cap: cap.or(EcbsConfig::default().ll_effort_cap),
        ..EcbsConfig::default()
    });
    let r = s.solve(&inst, &Budget::unlimited().with_time_limit(Duration::from_secs(60)));
    if let Some(sol) = r.outcome.solution() {
        let v = mapf_core::validate::validate(&inst, sol);
        println!("violations: {}", v.len());
    }
    println!("{}", serde_json_lite(&r.stats));
}

fn serde_json_lite(s: &mapf_core::Stats) -> String {
    format!(
        "status={:?} time={:.0}ms hl={} ll={} llsearch={} soc={:?} lb={:?} bypass={} root_conf={} ll/s={:.2}M",
        s.status,
        s.runtime_ms,
        s.hl_expanded,
        s.ll_expanded,
        s.ll_searches,
        s.soc,
        s.lb,
        s.bypasses,
        s.root_conflicts,
        s.ll_expanded as f64 / s.runtime_ms / 1e3
    )
}
