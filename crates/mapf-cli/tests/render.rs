//! `mapf render`'s still pictures, checked by their pixels as the browser test checks the
//! page's (without a browser): each agent on its cell at the timestep drawn, its path
//! ahead as a trail, a planted violation marked; and the bad inputs of
//! docs/bad-inputs.md's "Render" table, each with its exit code and message.

mod render_common;

use render_common::{Image, ROOM, WHITE, collision, is_mark_red, mapf_ok, near, page_colors, root, steps, temp};
use std::path::Path;
use std::process::Command;

/// A solved plan: its timesteps, its agents' colours, and its map and scenario files.
type Dense = (Vec<Vec<(u32, u32)>>, Vec<[u8; 3]>, [String; 2]);

/// Solves the first 60 agents of random-32-32-20-random-1 in `dir` (`plan.txt`) and
/// renders its page there (`plan.html`) for the agents' colours.
fn dense_plan(dir: &Path) -> Dense {
    let map = root().join("data/benchmarks/maps/random-32-32-20.map").display().to_string();
    let scen = root().join("data/benchmarks/scens/random-32-32-20-random-1.scen").display().to_string();
    mapf_ok(dir, &["solve", "-m", &map, "-a", &scen, "-k", "60", "-q", "-o", "plan.txt"]);
    mapf_ok(dir, &["render", "-m", &map, "-a", &scen, "--solution", "plan.txt", "-o", "plan.html"]);
    let plan = steps(&std::fs::read_to_string(dir.join("plan.txt")).unwrap());
    let colors = page_colors(&std::fs::read_to_string(dir.join("plan.html")).unwrap());
    (plan, colors, [map, scen])
}

/// The layout of docs/render.md: `panels` maps of `cells` cells of `cell` pixels, equal
/// margins around and between them, the title band above. The pixel at the centre of
/// cell `(x, y)` of panel `k`.
fn centre(image: &Image, panels: u32, cells: (u32, u32), cell: u32) -> impl Fn(u32, (u32, u32)) -> (u32, u32) {
    let margin = (image.width - panels * cells.0 * cell) / (panels + 1);
    let top = image.height - margin - cells.1 * cell;
    move |k, (x, y)| (margin + k * (cells.0 * cell + margin) + x * cell + cell / 2, top + y * cell + cell / 2)
}

/// `color` at `alpha` over white, as a trail is drawn.
fn over_white(color: [u8; 3], alpha: f64) -> [u8; 3] {
    color.map(|c| (f64::from(c) * alpha + 255.0 * (1.0 - alpha)).round() as u8)
}

#[test]
fn a_png_shows_each_agent_at_its_timestep_and_its_trail_ahead() {
    let dir = temp("png");
    let (plan, colors, [map, scen]) = dense_plan(&dir);
    let t = 5;
    mapf_ok(
        &dir,
        &["render", "-m", &map, "-a", &scen, "--solution", "plan.txt", "--at", "5", "--cell", "10", "-o", "still.png"],
    );
    let image = Image::decode(&std::fs::read(dir.join("still.png")).unwrap());
    let at = centre(&image, 1, (32, 32), 10);
    for (a, &cell) in plan[t].iter().enumerate() {
        let (x, y) = at(0, cell);
        let want = colors[a % colors.len()];
        assert_eq!(image.pixel(x, y), want, "agent {a} at {cell:?} at t = {t}");
    }
    // The cells an agent will pass, where nobody stands at t and no other path goes,
    // show its trail; the free cells nobody stands on, goes to or passes show white.
    let last = plan.len() - 1;
    let mut passed: Vec<Vec<usize>> = vec![Vec::new(); 32 * 32];
    for (a, _) in plan[0].iter().enumerate() {
        let end = (t..=last).rev().find(|&s| s == t || plan[s][a] != plan[s - 1][a]).unwrap();
        for step in &plan[t..=end] {
            let (x, y) = step[a];
            let list = &mut passed[(y * 32 + x) as usize];
            if !list.contains(&a) {
                list.push(a);
            }
        }
    }
    let (mut trails, mut blank) = (0, 0);
    let rows: Vec<String> = std::fs::read_to_string(&map).unwrap().lines().skip(4).map(String::from).collect();
    for y in 0..32u32 {
        for x in 0..32u32 {
            let cell = (x, y);
            let taken = plan[t].contains(&cell) || plan[last].contains(&cell);
            let (px, py) = at(0, cell);
            match passed[(y * 32 + x) as usize].as_slice() {
                [a] if !taken => {
                    let want = over_white(colors[a % colors.len()], 0.6);
                    // A thin line between the cells' centres: some pixel within 2 of
                    // the centre shows it.
                    let near_centre = (px - 2..=px + 2).flat_map(|x| (py - 2..=py + 2).map(move |y| (x, y)));
                    let seen = near_centre.map(|(x, y)| image.pixel(x, y)).any(|p| near(p, want, 3));
                    assert!(seen, "{cell:?} does not show agent {a}'s trail {want:?}");
                    trails += 1;
                }
                [] if !taken && rows[y as usize].as_bytes()[x as usize] == b'.' => {
                    assert_eq!(image.pixel(px, py), WHITE, "{cell:?} has nothing on it at t = {t}");
                    blank += 1;
                }
                _ => {}
            }
        }
    }
    assert!(trails >= 20 && blank >= 100, "{trails} trail cells and {blank} blank cells checked");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn several_timesteps_make_a_strip_and_an_svg_is_the_same_picture() {
    let dir = temp("strip");
    let (plan, colors, [map, scen]) = dense_plan(&dir);
    let last = plan.len() - 1;
    let times = format!("0,4,{last}");
    let args = ["render", "-m", &map, "-a", &scen, "--solution", "plan.txt", "--cell", "6", "--at", &times];
    mapf_ok(&dir, &[&args[..], &["-o", "strip.png"]].concat());
    let image = Image::decode(&std::fs::read(dir.join("strip.png")).unwrap());
    let at = centre(&image, 3, (32, 32), 6);
    for (k, t) in [0, 4, last].into_iter().enumerate() {
        for (a, &cell) in plan[t].iter().enumerate() {
            let (x, y) = at(k as u32, cell);
            assert_eq!(image.pixel(x, y), colors[a % colors.len()], "panel {k}: agent {a} at {cell:?} at t = {t}");
        }
    }
    let out = mapf_ok(&dir, &[&args[..], &["-o", "strip.svg"]].concat());
    assert!(out.starts_with("wrote strip.svg (3 panels, 6 px a cell): 60 agents"), "{out}");
    let svg = std::fs::read_to_string(dir.join("strip.svg")).unwrap();
    assert!(svg.starts_with("<svg") && svg.contains(&format!("t = {last}")), "{}", &svg[..200.min(svg.len())]);
    let filled = |c: [u8; 3]| format!("fill=\"#{:02X}{:02X}{:02X}\"", c[0], c[1], c[2]);
    assert!(svg.contains(&filled(colors[0])), "agent 0's colour is not in the SVG");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_png_marks_the_violations_of_its_timestep() {
    let dir = collision("png-marks");
    let out = mapf_ok(
        &dir,
        &["render", "-m", "room.map", "--solution", "bad.txt", "--at", "1,2", "--cell", "20", "-o", "bad.png"],
    );
    assert!(out.ends_with("2 agents, 5 timesteps, 2 violations marked\n"), "{out}");
    let image = Image::decode(&std::fs::read(dir.join("bad.png")).unwrap());
    let at = centre(&image, 2, (7, 3), 20);
    // The ring around (2,1): 0.8 cells from its centre, on the cell to its right.
    let ring = |k| {
        let (x, y) = at(k, (2, 1));
        image.pixel(x + 16, y)
    };
    assert!(!is_mark_red(ring(0)), "t = 1 is marked: {:?}", ring(0));
    assert!(is_mark_red(ring(1)), "t = 2 is not marked: {:?}", ring(1));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_step_off_the_map_is_drawn_and_marked_not_refused() {
    let dir = temp("off-map");
    std::fs::write(dir.join("room.map"), ROOM).unwrap();
    let off = "agents=1\nsolved=1\nstarts=(0,0),\ngoals=(2,0),\nsolution=\n0:(0,0),\n1:(9,0),\n2:(2,0),\n";
    std::fs::write(dir.join("off.txt"), off).unwrap();
    let out = mapf_ok(&dir, &["render", "-m", "room.map", "--solution", "off.txt", "-o", "off.html"]);
    assert!(out.ends_with("1 agents, 3 timesteps, 1 violation marked\n"), "{out}");
    let html = std::fs::read_to_string(dir.join("off.html")).unwrap();
    assert!(html.contains("t=1: agent 0 is on cell id"), "the page lists the invalid cell");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn k_draws_the_first_agents_only() {
    let dir = collision("first-k");
    // Agent 0 alone breaks no rule: the jump and the collision are agent 1's doing.
    let out = mapf_ok(&dir, &["render", "-m", "room.map", "--solution", "bad.txt", "-k", "1", "-o", "one.png"]);
    assert!(out.ends_with("1 agents, 5 timesteps, valid\n"), "{out}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Runs `mapf args` in a fresh folder holding `ok.map` (3x3, open), `ok.txt` (a valid
/// plan of one agent, (0,1) to (2,1)) and `files`, and asserts the exit code and that
/// `line` is one whole line of stderr. No run may panic.
fn refused(test: &str, files: &[(&str, &str)], args: &[&str], code: i32, line: &str) {
    let dir = temp(test);
    let ok_map = "type octile\nheight 3\nwidth 3\nmap\n...\n...\n...\n";
    let ok_plan = "agents=1\nsolved=1\nsolution=\n0:(0,1),\n1:(1,1),\n2:(2,1),\n";
    for (name, text) in [("ok.map", ok_map), ("ok.txt", ok_plan)].iter().chain(files) {
        std::fs::write(dir.join(name), text).unwrap();
    }
    let out = Command::new(env!("CARGO_BIN_EXE_mapf")).args(args).current_dir(&dir).output().expect("mapf runs");
    let stderr = String::from_utf8_lossy(&out.stderr);
    let shown = format!("mapf {}\nstderr:\n{stderr}", args.join(" "));
    assert_eq!(out.status.code(), Some(code), "{shown}");
    assert!(!stderr.contains("panicked"), "{shown}");
    assert!(stderr.lines().any(|l| l == line), "expected the line\n{line}\nin {shown}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// One test a bad input: `name: [files] [args] => "the line"` (exit 2).
macro_rules! render_refuses {
    ($name:ident: [$($file:expr => $text:expr),* $(,)?] [$($arg:expr),* $(,)?] => $line:expr) => {
        #[test]
        fn $name() {
            refused(stringify!($name), &[$(($file, $text)),*], &["render", $($arg),*], 2, $line);
        }
    };
}

render_refuses!(render_missing_solution: [] ["-m", "ok.map", "--solution", "nope.txt", "-o", "p.html"] =>
    "error: nope.txt: cannot read: No such file or directory (os error 2)");
render_refuses!(render_missing_map: [] ["-m", "nope.map", "--solution", "ok.txt", "-o", "p.html"] =>
    "error: nope.map: cannot read the file: No such file or directory (os error 2)");
render_refuses!(render_malformed_solution: ["bad.txt" => "agents=1\nsolution=\n0:(0,1),\n1:(1,1,\n"]
    ["-m", "ok.map", "--solution", "bad.txt", "-o", "p.html"] =>
    "error: bad.txt:4: malformed coordinate near \"(1,1,\"");
render_refuses!(render_unsolved_file: ["unsolved.txt" => "agents=1\nsolved=0\nsolution=\n"]
    ["-m", "ok.map", "--solution", "unsolved.txt", "-o", "p.html"] =>
    "error: unsolved.txt: the file holds no solution steps (solved=0): there is nothing to draw");
render_refuses!(render_at_beyond_the_plan: [] ["-m", "ok.map", "--solution", "ok.txt", "--at", "1,3", "-o", "p.png"] =>
    "error: --at 3: ok.txt has timesteps 0 to 2 only");
render_refuses!(render_unknown_extension: [] ["-m", "ok.map", "--solution", "ok.txt", "-o", "plan.gif"] =>
    "error: plan.gif: unknown output type '.gif' (expected .html, .png or .svg)");
render_refuses!(render_no_extension: [] ["-m", "ok.map", "--solution", "ok.txt", "-o", "plan"] =>
    "error: plan: the output needs an extension: .html, .png or .svg");
render_refuses!(render_at_on_a_page: [] ["-m", "ok.map", "--solution", "ok.txt", "--at", "1", "-o", "plan.html"] =>
    "error: --at is for .png and .svg pictures; the page plan.html shows every timestep at any zoom");
render_refuses!(render_no_instance_in_the_file: ["meet.txt" => "agents=2\nsolution=\n0:(0,1),(2,1),\n1:(1,1),(1,1),\n"]
    ["-m", "ok.map", "--solution", "meet.txt", "-o", "p.html"] =>
    "error: meet.txt: its starts and goals are no instance on ok.map: agents 0 and 1 share the goal (1,1); give \
     the scenario with --scen");
render_refuses!(render_output_folder_missing: [] ["-m", "ok.map", "--solution", "ok.txt", "-o", "nowhere/p.html"] =>
    "error: cannot write nowhere/p.html: No such file or directory (os error 2)");
render_refuses!(render_negative_at: [] ["-m", "ok.map", "--solution", "ok.txt", "--at", "-1", "-o", "p.png"] =>
    "error: invalid value '-1' for '--at <T>...': must be a whole number >= 0, not '-1'");
render_refuses!(render_k_beyond_the_file: [] ["-m", "ok.map", "--solution", "ok.txt", "-k", "3", "-o", "p.html"] =>
    "error: ok.txt: agents=1, fewer than the 3 agents -k asks for");
