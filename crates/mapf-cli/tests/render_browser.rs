//! `mapf render`'s page in a real browser: headless Chromium, driven by chromedriver
//! over the WebDriver HTTP API, opens a rendered plan and steps through it with the
//! page's own controls (its buttons, slider, step keys and list of violations); the
//! screenshots' pixels are checked at the cells where the solution file puts given
//! agents, and a planted violation must be marked where and when it happens.
//!
//! Chromium comes from Debian's `chromium` and `chromium-driver` packages, installed
//! here when missing; if they cannot be installed, the tests fail saying why.
//!
//! The frame rate of docs/render.md is measured by the ignored test `frame_rate`:
//! `cargo test -p mapf-cli --test render_browser -- --ignored --nocapture frame_rate`.

mod render_common;

use render_common::{Image, WHITE, collision, is_mark_red, mapf_ok, near, page_colors, root, steps, temp};
use serde_json::{Value, json};
use std::io::{Read, Write};
use std::net::{TcpListener, TcpStream};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::Mutex;
use std::time::{Duration, Instant};

const CHROMIUM: &str = "/usr/bin/chromium";
const CHROMEDRIVER: &str = "/usr/bin/chromedriver";

/// Installs Chromium and its driver when either is missing (once per process), or fails.
fn ensure_browser() {
    static INSTALL: Mutex<()> = Mutex::new(());
    let _one_at_a_time = INSTALL.lock().unwrap_or_else(|e| e.into_inner());
    let present = || Path::new(CHROMIUM).exists() && Path::new(CHROMEDRIVER).exists();
    if present() {
        return;
    }
    let apt = |args: &[&str]| Command::new("apt-get").args(args).env("DEBIAN_FRONTEND", "noninteractive").output();
    let install = ["install", "-y", "--no-install-recommends", "chromium", "chromium-driver"];
    let mut report = String::new();
    // Installing straight away works when the package lists are fresh; otherwise update
    // them and try again.
    for update_first in [false, true] {
        if update_first {
            match apt(&["update"]) {
                Ok(out) => report.push_str(&String::from_utf8_lossy(&out.stderr)),
                Err(e) => report.push_str(&format!("apt-get update: {e}\n")),
            }
        }
        match apt(&install) {
            Ok(out) if out.status.success() && present() => return,
            Ok(out) => report.push_str(&format!(
                "apt-get {} exited with {}: {}\n",
                install.join(" "),
                out.status,
                tail(&String::from_utf8_lossy(&out.stderr))
            )),
            Err(e) => report.push_str(&format!("apt-get cannot run: {e}\n")),
        }
    }
    panic!("the browser tests need {CHROMIUM} and {CHROMEDRIVER} and could not install them:\n{report}");
}

/// The last lines of `text`.
fn tail(text: &str) -> String {
    let lines: Vec<&str> = text.lines().collect();
    lines[lines.len().saturating_sub(8)..].join("\n")
}

/// One HTTP/1.1 request to `127.0.0.1:port`, its JSON answer's `value`. A WebDriver
/// error fails the test with its message.
fn request(port: u16, method: &str, path: &str, body: Option<&Value>) -> Value {
    let mut stream = TcpStream::connect(("127.0.0.1", port)).unwrap_or_else(|e| panic!("chromedriver: {e}"));
    stream.set_read_timeout(Some(Duration::from_secs(120))).unwrap();
    let body = body.map(Value::to_string).unwrap_or_default();
    let head = format!(
        "{method} {path} HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nContent-Type: application/json\r\n\
         Content-Length: {}\r\nConnection: close\r\n\r\n",
        body.len()
    );
    stream.write_all(head.as_bytes()).and_then(|()| stream.write_all(body.as_bytes())).unwrap();
    // chromedriver may keep the connection open: read the headers, then the body's length.
    let mut raw = Vec::new();
    let mut buf = [0u8; 65536];
    let split = loop {
        if let Some(at) = raw.windows(4).position(|w| w == b"\r\n\r\n") {
            break at;
        }
        let n = stream.read(&mut buf).unwrap();
        assert!(n > 0, "{method} {path}: the connection closed before the answer's headers");
        raw.extend_from_slice(&buf[..n]);
    };
    let headers = String::from_utf8_lossy(&raw[..split]).to_ascii_lowercase();
    let length = headers.lines().find_map(|l| l.strip_prefix("content-length:")).map(|n| n.trim().parse::<usize>());
    let mut payload = raw[split + 4..].to_vec();
    match length {
        Some(Ok(n)) => {
            while payload.len() < n {
                let got = stream.read(&mut buf).unwrap();
                assert!(got > 0, "{method} {path}: the answer ended after {} of {n} bytes", payload.len());
                payload.extend_from_slice(&buf[..got]);
            }
        }
        _ => {
            stream.read_to_end(&mut payload).unwrap();
            if headers.contains("transfer-encoding: chunked") {
                payload = unchunk(&payload);
            }
        }
    }
    let answer: Value = serde_json::from_slice(&payload)
        .unwrap_or_else(|e| panic!("{method} {path}: not JSON ({e}): {}", String::from_utf8_lossy(&payload)));
    let value = answer.get("value").cloned().unwrap_or(Value::Null);
    if let Some(error) = value.get("error") {
        panic!("{method} {path}: {error}: {}", value["message"]);
    }
    value
}

/// The body of a chunked HTTP answer.
fn unchunk(mut data: &[u8]) -> Vec<u8> {
    let mut out = Vec::new();
    loop {
        let end = data.windows(2).position(|w| w == b"\r\n").expect("a chunk size");
        let size = usize::from_str_radix(String::from_utf8_lossy(&data[..end]).trim(), 16).expect("a hex size");
        if size == 0 {
            return out;
        }
        out.extend_from_slice(&data[end + 2..end + 2 + size]);
        data = &data[end + 4 + size..];
    }
}

/// Standard base64 (the screenshots).
fn unbase64(text: &str) -> Vec<u8> {
    let value = |c: u8| match c {
        b'A'..=b'Z' => c - b'A',
        b'a'..=b'z' => c - b'a' + 26,
        b'0'..=b'9' => c - b'0' + 52,
        b'+' => 62,
        b'/' => 63,
        _ => panic!("not base64: {c}"),
    };
    let digits: Vec<u8> = text.bytes().filter(|&c| c != b'=' && !c.is_ascii_whitespace()).map(value).collect();
    let mut out = Vec::with_capacity(digits.len() * 3 / 4);
    for group in digits.chunks(4) {
        let word = group.iter().enumerate().fold(0u32, |w, (i, &d)| w | u32::from(d) << (18 - 6 * i));
        out.extend(word.to_be_bytes()[1..group.len()].iter());
    }
    out
}

/// A chromedriver this test started, with one browser session. Dropping it ends both.
struct Browser {
    driver: Child,
    port: u16,
    session: String,
    profile: PathBuf,
}

impl Browser {
    fn start(test: &str) -> Browser {
        ensure_browser();
        let port = TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
        let driver = Command::new(CHROMEDRIVER)
            .arg(format!("--port={port}"))
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap_or_else(|e| panic!("{CHROMEDRIVER} cannot start: {e}"));
        let started = Instant::now();
        while TcpStream::connect(("127.0.0.1", port)).is_err() {
            assert!(started.elapsed() < Duration::from_secs(20), "chromedriver did not listen on port {port}");
            std::thread::sleep(Duration::from_millis(50));
        }
        let profile = temp(&format!("{test}-profile"));
        let args = [
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--window-size=1280,800",
            "--hide-scrollbars",
        ];
        let mut args: Vec<String> = args.iter().map(|a| a.to_string()).collect();
        args.push(format!("--user-data-dir={}", profile.display()));
        let caps = json!({"capabilities": {"alwaysMatch": {
            "browserName": "chrome",
            "goog:chromeOptions": {"binary": CHROMIUM, "args": args},
        }}});
        let mut browser = Browser { driver, port, session: String::new(), profile };
        let session = request(port, "POST", "/session", Some(&caps));
        browser.session = session["sessionId"].as_str().expect("a session id").to_string();
        browser
    }

    fn call(&self, method: &str, path: &str, body: Option<Value>) -> Value {
        request(self.port, method, &format!("/session/{}{path}", self.session), body.as_ref())
    }

    /// Opens `file` and waits for the page to show its first timestep.
    fn open(&self, file: &Path) {
        let url = format!("file://{}", file.canonicalize().unwrap().display());
        self.call("POST", "/url", Some(json!({"url": url})));
        self.wait_for_t(0);
    }

    fn element(&self, css: &str) -> String {
        let found = self.call("POST", "/element", Some(json!({"using": "css selector", "value": css})));
        found.as_object().and_then(|o| o.values().next()).and_then(Value::as_str).expect("an element id").to_string()
    }

    fn click(&self, css: &str) {
        let id = self.element(css);
        self.call("POST", &format!("/element/{id}/click"), Some(json!({})));
    }

    fn text(&self, css: &str) -> String {
        let id = self.element(css);
        self.call("GET", &format!("/element/{id}/text"), None).as_str().unwrap_or_default().to_string()
    }

    fn attribute(&self, css: &str, name: &str) -> Option<String> {
        let id = self.element(css);
        self.call("GET", &format!("/element/{id}/attribute/{name}"), None).as_str().map(str::to_string)
    }

    /// The element's box in CSS pixels: x, y, width, height.
    fn rect(&self, css: &str) -> [f64; 4] {
        let id = self.element(css);
        let r = self.call("GET", &format!("/element/{id}/rect"), None);
        ["x", "y", "width", "height"].map(|k| r[k].as_f64().expect("a number"))
    }

    /// Presses and releases `key` (a WebDriver key code such as `\u{E014}`, right).
    fn key(&self, key: &str) {
        let actions = json!({"actions": [{"type": "key", "id": "keyboard", "actions": [
            {"type": "keyDown", "value": key}, {"type": "keyUp", "value": key}]}]});
        self.call("POST", "/actions", Some(actions));
    }

    /// Moves the mouse to the viewport's point `(x, y)` and clicks there.
    fn click_at(&self, x: f64, y: f64) {
        let actions = json!({"actions": [{"type": "pointer", "id": "mouse", "parameters": {"pointerType": "mouse"},
            "actions": [
                {"type": "pointerMove", "x": x.round() as i64, "y": y.round() as i64, "origin": "viewport", "duration": 0},
                {"type": "pointerDown", "button": 0}, {"type": "pointerUp", "button": 0}]}]});
        self.call("POST", "/actions", Some(actions));
    }

    /// The timestep the page shows (its `data-t`).
    fn t(&self) -> Option<usize> {
        self.attribute("body", "data-t").and_then(|t| t.parse().ok())
    }

    fn wait_for_t(&self, t: usize) {
        let started = Instant::now();
        while self.t() != Some(t) {
            assert!(started.elapsed() < Duration::from_secs(10), "the page shows t = {:?}, not {t}", self.t());
            std::thread::sleep(Duration::from_millis(20));
        }
        // The frame that set data-t drew the canvas too; let it reach the screen.
        std::thread::sleep(Duration::from_millis(100));
    }

    fn screenshot(&self) -> Image {
        let text = self.call("GET", "/screenshot", None);
        Image::decode(&unbase64(text.as_str().expect("base64 PNG")))
    }

    /// Where the page draws cell centres: `(x, y)` to a viewport pixel.
    fn cells(&self) -> impl Fn((u32, u32)) -> (f64, f64) + use<> {
        let [left, top, ..] = self.rect("#canvas");
        let view = self.attribute("#canvas", "data-view").expect("the canvas's data-view");
        let v: Vec<f64> = view.split(' ').map(|n| n.parse().expect("a number")).collect();
        let (s, ox, oy) = (v[0], v[1], v[2]);
        move |(x, y)| (left + ox + (f64::from(x) + 0.5) * s, top + oy + (f64::from(y) + 0.5) * s)
    }
}

impl Drop for Browser {
    fn drop(&mut self) {
        if !self.session.is_empty() {
            let _ = TcpStream::connect(("127.0.0.1", self.port)).map(|mut s| {
                let head = format!(
                    "DELETE /session/{} HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Length: 0\r\nConnection: close\r\n\r\n",
                    self.session
                );
                // One read: the answer, once the browser is closed (chromedriver may keep
                // the connection open after it).
                let _ = s.set_read_timeout(Some(Duration::from_secs(20)));
                let _ = s.write_all(head.as_bytes());
                let _ = s.read(&mut [0u8; 4096]);
            });
        }
        let _ = self.driver.kill();
        let _ = self.driver.wait();
        let _ = std::fs::remove_dir_all(&self.profile);
    }
}

const RIGHT: &str = "\u{E014}";
const LEFT: &str = "\u{E012}";
const END: &str = "\u{E010}";
const HOME: &str = "\u{E011}";

/// Asserts that the screenshot shows, at each agent's cell at `t`, that agent's colour,
/// and white at free cells with neither agent nor goal.
fn check_positions(browser: &Browser, plan: &[Vec<(u32, u32)>], colors: &[[u8; 3]], goals: &[(u32, u32)], t: usize) {
    let shot = browser.screenshot();
    let to_pixel = browser.cells();
    // Zoomed in, some cells are out of view.
    let [left, top, width, height] = browser.rect("#canvas");
    let (width, height) = (width.min(f64::from(shot.width) - left), height.min(f64::from(shot.height) - top));
    let in_view = |cell| {
        let (x, y) = to_pixel(cell);
        x >= left && y >= top && x < left + width && y < top + height
    };
    let here = &plan[t.min(plan.len() - 1)];
    let mut checked = 0;
    for (a, &cell) in here.iter().enumerate() {
        // Two agents on one cell show only one of them.
        if here.iter().filter(|&&c| c == cell).count() > 1 || !in_view(cell) {
            continue;
        }
        let (x, y) = to_pixel(cell);
        let got = shot.pixel(x as u32, y as u32);
        let want = colors[a % colors.len()];
        assert!(near(got, want, 4), "t={t}: agent {a} at {cell:?} (pixel {x:.0},{y:.0}) shows {got:?}, not {want:?}");
        checked += 1;
    }
    assert!(checked > 0, "no agent checked at t={t}");
    // Free cells nobody is on: a few of them must be the map's white.
    let map = root().join("data/benchmarks/maps/random-32-32-20.map");
    let rows: Vec<String> = std::fs::read_to_string(map).unwrap().lines().skip(4).map(String::from).collect();
    let empty = (0..32u32)
        .flat_map(|y| (0..32u32).map(move |x| (x, y)))
        .filter(|&(x, y)| rows[y as usize].as_bytes()[x as usize] == b'.')
        .filter(|&c| !here.contains(&c) && !goals.contains(&c) && in_view(c))
        .take(20);
    for cell in empty {
        let (x, y) = to_pixel(cell);
        assert_eq!(shot.pixel(x as u32, y as u32), WHITE, "t={t}: the empty cell {cell:?} is not white");
    }
}

#[test]
fn the_page_shows_each_agent_where_the_plan_puts_it() {
    let started = Instant::now();
    let dir = temp("positions");
    let map = root().join("data/benchmarks/maps/random-32-32-20.map");
    let scen = root().join("data/benchmarks/scens/random-32-32-20-random-1.scen");
    let (map, scen) = (map.to_str().unwrap(), scen.to_str().unwrap());
    mapf_ok(&dir, &["solve", "-m", map, "-a", scen, "-k", "120", "-q", "-o", "plan.txt"]);
    mapf_ok(&dir, &["render", "-m", map, "-a", scen, "--solution", "plan.txt", "-o", "plan.html"]);
    let plan = steps(&std::fs::read_to_string(dir.join("plan.txt")).unwrap());
    let colors = page_colors(&std::fs::read_to_string(dir.join("plan.html")).unwrap());
    let goals = plan[plan.len() - 1].clone();
    let last = plan.len() - 1;

    let browser = Browser::start("positions");
    browser.open(&dir.join("plan.html"));
    let loaded = browser.call(
        "POST",
        "/execute/sync",
        Some(json!({
        "script": "return performance.getEntriesByType('resource').map(e => e.name);", "args": []})),
    );
    assert_eq!(loaded, json!([]), "the page loaded something besides itself");
    check_positions(&browser, &plan, &colors, &goals, 0);

    // The step button, three times.
    for _ in 0..3 {
        browser.click("#fwd");
    }
    browser.wait_for_t(3);
    check_positions(&browser, &plan, &colors, &goals, 3);

    // The step keys: two on, one back.
    browser.key(RIGHT);
    browser.key(RIGHT);
    browser.key(LEFT);
    browser.wait_for_t(4);
    check_positions(&browser, &plan, &colors, &goals, 4);

    // The slider, clicked in its middle.
    browser.click("#slider");
    std::thread::sleep(Duration::from_millis(200));
    let middle = browser.t().expect("a timestep");
    assert!(middle > last / 4 && middle < last * 3 / 4, "the slider's middle is t = {middle} of {last}");
    check_positions(&browser, &plan, &colors, &goals, middle);

    browser.key(END);
    browser.wait_for_t(last);
    check_positions(&browser, &plan, &colors, &goals, last);
    assert_eq!(browser.text("#tlabel"), format!("t = {last} / {last}"));

    // Zoomed in twice with the + key (around the middle), then fitted again with 0.
    let scale = |b: &Browser| -> f64 {
        let view = b.attribute("#canvas", "data-view").expect("the canvas's data-view");
        view.split(' ').next().and_then(|s| s.parse().ok()).expect("a scale")
    };
    let fitted = scale(&browser);
    browser.key("+");
    browser.key("+");
    let started_zoom = Instant::now();
    while (scale(&browser) / fitted - 1.5625).abs() > 1e-9 {
        assert!(
            started_zoom.elapsed() < Duration::from_secs(10),
            "+ twice gave the scale {}",
            scale(&browser) / fitted
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(100));
    check_positions(&browser, &plan, &colors, &goals, last);
    browser.key("0");

    // Play from the start at 16 steps a second, then pause.
    browser.key(HOME);
    browser.wait_for_t(0);
    browser.click("#speed option[value='16']");
    browser.click("#play");
    std::thread::sleep(Duration::from_millis(700));
    browser.click("#play");
    let reached = browser.t().expect("a timestep");
    assert!(reached >= 3, "16 steps a second for 0.7 s reached only t = {reached}");

    // Clicking an agent names it, with its start, goal and arrival.
    browser.key(HOME);
    browser.wait_for_t(0);
    let agent = 7;
    let (x, y) = browser.cells()(plan[0][agent]);
    browser.click_at(x, y);
    std::thread::sleep(Duration::from_millis(150));
    let info = browser.text("#info");
    let (sx, sy) = plan[0][agent];
    let (gx, gy) = goals[agent];
    assert!(
        info.starts_with(&format!("agent {agent}\nstart ({sx},{sy}), goal ({gx},{gy})\narrives at t = ")),
        "{info}"
    );
    eprintln!(
        "the page of 120 agents and {} timesteps: checked in {:.1} s",
        plan.len(),
        started.elapsed().as_secs_f64()
    );
    drop(browser);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_planted_violation_is_listed_and_marked_at_its_timestep() {
    let started = Instant::now();
    let dir = collision("violation");
    let out = mapf_ok(&dir, &["render", "-m", "room.map", "--solution", "bad.txt", "-o", "bad.html"]);
    assert!(out.contains("violations marked"), "{out}");
    let colors = page_colors(&std::fs::read_to_string(dir.join("bad.html")).unwrap());

    let browser = Browser::start("violation");
    browser.open(&dir.join("bad.html"));
    assert_eq!(browser.text("#markhead"), "Violations (2)");
    // The jump (5,1) -> (2,1) and the collision on (2,1), both at t = 2.
    let list = browser.text("#marks");
    assert!(list.contains("t=2: agent 1 jumps from (5,1) to (2,1)"), "{list}");
    assert!(list.contains("t=2: vertex conflict between agents 0 and 1 at (2,1)"), "{list}");

    // Nothing is marked before the violation.
    let ring = |b: &Browser| {
        let to_pixel = b.cells();
        let (cx, cy) = to_pixel((2, 1));
        let (right, _) = to_pixel((3, 1));
        let s = right - cx;
        let r = (0.8 * s).max(8.0);
        (cx + r, cy, to_pixel)
    };
    let (rx, ry, _) = ring(&browser);
    assert!(!is_mark_red(browser.screenshot().pixel(rx as u32, ry as u32)), "a mark at t = 0");

    browser.click("#marks li:nth-child(2) button");
    browser.wait_for_t(2);
    let (rx, ry, to_pixel) = ring(&browser);
    let shot = browser.screenshot();
    assert!(
        is_mark_red(shot.pixel(rx as u32, ry as u32)),
        "no mark around (2,1) at t = 2: {:?}",
        shot.pixel(rx as u32, ry as u32)
    );
    // The agents there: agent 1 is drawn over agent 0.
    let (cx, cy) = to_pixel((2, 1));
    assert!(near(shot.pixel(cx as u32, cy as u32), colors[1], 4), "agent 1 is not on (2,1) at t = 2");
    assert!(browser.text("#info").starts_with("agent 0\n"), "the violation's first agent is shown");

    // One step on, the mark is gone.
    browser.key(RIGHT);
    browser.wait_for_t(3);
    let (rx, ry, _) = ring(&browser);
    assert!(!is_mark_red(browser.screenshot().pixel(rx as u32, ry as u32)), "the mark stays after t = 2");
    eprintln!("the planted violation: checked in {:.1} s", started.elapsed().as_secs_f64());
    drop(browser);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The frame rate and file size of docs/render.md: PB-ECBS's plan of 4000 warehouse
/// agents (or the plan in `MAPF_RENDER_PLAN`), played at 8 timesteps a second for 5 s
/// while the page counts its animation frames.
#[test]
#[ignore = "a measurement: solves 4000 agents first; run it with --nocapture"]
fn frame_rate() {
    let dir = temp("frame-rate");
    let map = root().join("data/benchmarks/maps/warehouse-20-40-10-2-2.map");
    let scen = root().join("data/benchmarks/scens/warehouse-20-40-10-2-2-10000agents-1.scen");
    let (map, scen) = (map.to_str().unwrap(), scen.to_str().unwrap());
    let plan = match std::env::var("MAPF_RENDER_PLAN") {
        Ok(path) => PathBuf::from(path),
        Err(_) => {
            let args = ["solve", "-m", map, "-a", scen, "-k", "4000", "--algo", "pb-ecbs", "--threads", "2"];
            mapf_ok(&dir, &[&args[..], &["-q", "-o", "w4000.txt"]].concat());
            dir.join("w4000.txt")
        }
    };
    let plan = plan.to_str().unwrap();
    let t0 = Instant::now();
    mapf_ok(&dir, &["render", "-m", map, "-a", scen, "--solution", plan, "-o", "w4000.html"]);
    let render_s = t0.elapsed().as_secs_f64();
    let size = std::fs::metadata(dir.join("w4000.html")).unwrap().len();

    let browser = Browser::start("frame-rate");
    let t0 = Instant::now();
    browser.open(&dir.join("w4000.html"));
    let open_s = t0.elapsed().as_secs_f64();
    browser.click("#speed option[value='8']");
    browser.click("#play");
    browser.call("POST", "/timeouts", Some(json!({"script": 60000})));
    let counted = browser.call(
        "POST",
        "/execute/async",
        Some(json!({"args": [], "script": "
        const done = arguments[arguments.length - 1];
        const stamps = [];
        const tick = (ms) => { stamps.push(ms); if (ms - stamps[0] < 5000) requestAnimationFrame(tick);
            else done({frames: stamps.length - 1, ms: ms - stamps[0],
                       worst: Math.max(...stamps.slice(1).map((s, i) => s - stamps[i]))}); };
        requestAnimationFrame(tick);"})),
    );
    let frames = counted["frames"].as_f64().unwrap();
    let ms = counted["ms"].as_f64().unwrap();
    let t_end = browser.t().unwrap();
    eprintln!(
        "w4000.html: {size} bytes ({:.2} MB), written in {render_s:.2} s, opened in {open_s:.2} s; \
         playing: {frames} frames in {:.2} s = {:.1} frames/s, longest frame {:.1} ms; reached t = {t_end}",
        size as f64 / 1e6,
        ms / 1000.0,
        frames * 1000.0 / ms,
        counted["worst"].as_f64().unwrap()
    );
    assert!(t_end > 0, "the plan did not play");
    drop(browser);
    std::fs::remove_dir_all(&dir).unwrap();
}
