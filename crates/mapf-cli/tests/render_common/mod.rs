//! What the tests of `mapf render` share: running the binary, the plans they draw (a
//! solution file's positions, read back as the tests' own oracle), the colours a page
//! gives its agents, and PNG pixels.
#![allow(dead_code, reason = "each test file uses its own part")]

use std::path::{Path, PathBuf};
use std::process::Command;

/// A fresh folder for one test.
pub fn temp(test: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("mapf-render-{}-{test}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The repository's root.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Runs `mapf args` in `dir`, asserts it exits 0 without a panic, and returns stdout.
pub fn mapf_ok(dir: &Path, args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_mapf")).args(args).current_dir(dir).output().expect("mapf runs");
    let (stdout, stderr) = (String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "mapf {}\nstdout:\n{stdout}\nstderr:\n{stderr}", args.join(" "));
    stdout.into_owned()
}

/// Every timestep of a solution file: `steps[t][agent] = (x, y)`.
pub fn steps(solution: &str) -> Vec<Vec<(u32, u32)>> {
    let body = solution.split_once("solution=\n").expect("a solution= block").1;
    body.lines()
        .filter(|l| !l.trim().is_empty())
        .map(|line| {
            let (_, cells) = line.split_once(':').expect("t:(x,y),...");
            cells
                .split("),")
                .filter(|c| !c.trim().is_empty())
                .map(|c| {
                    let (x, y) = c.trim_start_matches('(').trim_end_matches(')').split_once(',').expect("(x,y)");
                    (x.parse().expect("x"), y.parse().expect("y"))
                })
                .collect()
        })
        .collect()
}

/// The agents' colours of a rendered page (agent `a` has `colors[a % colors.len()]`),
/// read from the plan the page carries.
pub fn page_colors(html: &str) -> Vec<[u8; 3]> {
    let start = html.find("id=\"plan\">").expect("the page's plan") + "id=\"plan\">".len();
    let end = start + html[start..].find("</script>").expect("the plan's end");
    let plan: serde_json::Value = serde_json::from_str(&html[start..end]).expect("the plan is JSON");
    plan["colors"]
        .as_array()
        .expect("colors")
        .iter()
        .map(|c| {
            let hex = c.as_str().expect("#rrggbb").trim_start_matches('#');
            let byte = |i: usize| u8::from_str_radix(&hex[i..i + 2], 16).expect("hex");
            [byte(0), byte(2), byte(4)]
        })
        .collect()
}

/// A decoded PNG, as RGB.
#[derive(Debug)]
pub struct Image {
    pub width: u32,
    pub height: u32,
    rgb: Vec<u8>,
}

impl Image {
    pub fn decode(bytes: &[u8]) -> Image {
        let mut reader = png::Decoder::new(std::io::Cursor::new(bytes)).read_info().expect("a PNG");
        let mut buf = vec![0; reader.output_buffer_size()];
        let info = reader.next_frame(&mut buf).expect("a PNG frame");
        assert_eq!(info.bit_depth, png::BitDepth::Eight, "8-bit PNG");
        let channels = match info.color_type {
            png::ColorType::Rgb => 3,
            png::ColorType::Rgba => 4,
            other => panic!("unexpected PNG colour type {other:?}"),
        };
        let rgb = buf[..info.buffer_size()].chunks(channels).flat_map(|p| [p[0], p[1], p[2]]).collect();
        Image { width: info.width, height: info.height, rgb }
    }

    pub fn pixel(&self, x: u32, y: u32) -> [u8; 3] {
        assert!(x < self.width && y < self.height, "({x},{y}) is outside the {}x{} image", self.width, self.height);
        let i = 3 * (y as usize * self.width as usize + x as usize);
        [self.rgb[i], self.rgb[i + 1], self.rgb[i + 2]]
    }
}

/// Whether two colours are equal within `tolerance` a channel.
pub fn near(a: [u8; 3], b: [u8; 3], tolerance: u8) -> bool {
    a.iter().zip(b).all(|(&p, q)| p.abs_diff(q) <= tolerance)
}

/// The red of the violations' marks, as a test recognises it.
pub fn is_mark_red([r, g, b]: [u8; 3]) -> bool {
    r > 190 && g < 60 && b < 60
}

pub const WHITE: [u8; 3] = [255, 255, 255];

/// A 7x3 room where two agents cross; at t = 2 agent 1 jumps from (5,1) onto agent 0's
/// cell (2,1): a jump and a vertex conflict, nothing else.
pub const ROOM: &str = "type octile\nheight 3\nwidth 7\nmap\n.......\n.......\n.......\n";
pub const COLLISION: &str = "agents=2\nsolved=1\nsolution=\n0:(0,1),(6,1),\n1:(1,1),(5,1),\n2:(2,1),(2,1),\n\
                             3:(3,1),(2,0),\n4:(4,1),(1,0),\n";

/// A fresh folder for one test holding `room.map` ([`ROOM`]) and `bad.txt` ([`COLLISION`]).
pub fn collision(test: &str) -> PathBuf {
    let dir = temp(test);
    std::fs::write(dir.join("room.map"), ROOM).unwrap();
    std::fs::write(dir.join("bad.txt"), COLLISION).unwrap();
    dir
}
