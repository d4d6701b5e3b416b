//! Solves one MovingAI instance with ECBS and prints the stats (a development aid):
//! `solve MAP SCEN K [nobypass]`; `MAPF_LL_CAP=N` sets the low-level cap,
//! `MAPF_CHOICE=earliest|busiest|seed:N:FIRST` the split rule, `MAPF_SECONDS` the time
//! limit (60).
#![allow(clippy::print_stdout)]
use ecbs_serial::{ConflictChoice, Ecbs, EcbsConfig};
use mapf_core::{Budget, Solver};
use std::path::Path;
use std::time::Duration;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let inst =
        mapf_core::movingai::load_instance(Path::new(&args[1]), Path::new(&args[2]), args[3].parse().unwrap()).unwrap();
    let bypass = args.get(4).is_none_or(|s| s != "nobypass");
    let env = |name: &str| std::env::var(name).ok();
    let cap = env("MAPF_LL_CAP").map(|s| s.parse().unwrap());
    let choice = match env("MAPF_CHOICE").as_deref() {
        None | Some("earliest") => ConflictChoice::Earliest,
        Some("busiest") => ConflictChoice::Busiest,
        Some(s) => {
            let (seed, first) = s.strip_prefix("seed:").and_then(|r| r.split_once(':')).expect("seed:N:FIRST");
            ConflictChoice::Seeded { seed: seed.parse().unwrap(), first: first.parse().unwrap() }
        }
    };
    let secs = env("MAPF_SECONDS").map_or(60, |s| s.parse().unwrap());
    let ll_effort_cap = cap.or(EcbsConfig::default().ll_effort_cap);
    let mut s = Ecbs::new(EcbsConfig { w: 2.0, bypass, ll_effort_cap, choice, ..EcbsConfig::default() });
    let r = s.solve(&inst, &Budget::unlimited().with_time_limit(Duration::from_secs(secs)));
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
