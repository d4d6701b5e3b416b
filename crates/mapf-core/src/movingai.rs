//! MovingAI `.map` and `.scen` files (docs/design.md section 1): parsers that name the line and
//! the reason of every error, writers whose output the parsers read back, and
//! [`load_instance`], which turns a map and the first K rows of a scenario into an
//! [`Instance`].
//!
//! Lines in errors are 1-based (line 0 means "not about one line"); cells are named by `x`
//! and `y` from 0, as `.scen` files name them.

use crate::grid::{Cell, Grid};
use crate::instance::{Instance, InstanceError};
use std::collections::VecDeque;
use std::fmt;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use thiserror::Error;

/// The largest accepted width or height of a map.
pub const MAX_SIDE: u64 = 1 << 16;
/// The largest accepted number of cells (`width * height`) of a map.
pub const MAX_CELLS: u64 = 1 << 28;

/// A malformed or unreadable MovingAI file.
///
/// Displays as `{file}:{line}: {reason}`, dropping the file when it is unknown (`line
/// {line}: {reason}`) and the line when it is 0 (`{file}: {reason}`).
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub struct ParseError {
    pub file: Option<PathBuf>,
    /// 1-based line number, or 0 if the error is not about one line.
    pub line: usize,
    pub reason: String,
}

impl ParseError {
    pub fn new(line: usize, reason: impl Into<String>) -> ParseError {
        ParseError { file: None, line, reason: reason.into() }
    }

    /// The same error, attributed to `path`.
    pub fn with_file(mut self, path: impl Into<PathBuf>) -> ParseError {
        self.file = Some(path.into());
        self
    }
}

impl fmt::Display for ParseError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match (&self.file, self.line) {
            (Some(file), 0) => write!(f, "{}: {}", file.display(), self.reason),
            (Some(file), line) => write!(f, "{}:{line}: {}", file.display(), self.reason),
            (None, 0) => f.write_str(&self.reason),
            (None, line) => write!(f, "line {line}: {}", self.reason),
        }
    }
}

/// Why a map and a scenario do not make an instance.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum LoadError {
    /// One of the two files is unreadable or malformed.
    #[error(transparent)]
    Parse(#[from] ParseError),
    /// A scenario line names another map (compared by basename).
    #[error(
        "{}: the scenario is for map '{scen_map}' but the map file is '{map_file}'",
        at(scen_file, *line)
    )]
    MapMismatch { scen_file: PathBuf, line: usize, scen_map: String, map_file: String },
    /// A scenario line gives another map size than the map file has.
    #[error(
        "{}: the scenario says the map is {scen_width}x{scen_height} but '{map_file}' is \
         {map_width}x{map_height}",
        at(scen_file, *line)
    )]
    SizeMismatch {
        scen_file: PathBuf,
        line: usize,
        scen_width: u32,
        scen_height: u32,
        map_file: String,
        map_width: u32,
        map_height: u32,
    },
    /// The agents do not make a valid instance; `line` is the scenario line of the
    /// offending agent (0 for `NoAgents` and `TooManyAgents`).
    #[error("{}: {error}", at(file, *line))]
    Instance { file: PathBuf, line: usize, error: InstanceError },
}

fn at(file: &Path, line: usize) -> String {
    match line {
        0 => file.display().to_string(),
        _ => format!("{}:{line}", file.display()),
    }
}

/// The lines of `text`, numbered from 1, without `\r\n` / `\n` and without a leading BOM.
fn numbered_lines(text: &str) -> impl Iterator<Item = (usize, &str)> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    text.split('\n').map(|l| l.strip_suffix('\r').unwrap_or(l)).enumerate().map(|(i, l)| (i + 1, l))
}

/// The file name part of a path written with `/` or `\` separators.
pub fn basename(path: &str) -> &str {
    path.rsplit(['/', '\\']).next().unwrap_or(path)
}

fn read_text(path: &Path) -> Result<String, ParseError> {
    std::fs::read_to_string(path).map_err(|e| ParseError::new(0, format!("cannot read the file: {e}")).with_file(path))
}

// ---------------------------------------------------------------------------------------
// .map

/// Reads a MovingAI `.map` file; errors name the file.
pub fn read_map(path: &Path) -> Result<Grid, ParseError> {
    parse_map(&read_text(path)?).map_err(|e| e.with_file(path))
}

/// Parses a MovingAI `.map`: the header lines `type octile`, `height H`, `width W` in any
/// order (blank lines and extra spaces allowed; `type` may be missing but, if present,
/// must be `octile`), the line `map`, then exactly H rows of exactly W characters.
/// `.` `G` `S` are free, `@` `O` `T` `W` blocked. Trailing spaces on a row and blank
/// lines after the last row are ignored; CRLF line endings are accepted.
pub fn parse_map(text: &str) -> Result<Grid, ParseError> {
    if text.trim_start_matches('\u{feff}').trim().is_empty() {
        return Err(ParseError::new(
            0,
            "the file is empty (expected 'type octile', 'height H', 'width W', 'map', then H rows)",
        ));
    }
    let lines: Vec<(usize, &str)> = numbered_lines(text).collect();
    let mut height: Option<(u32, usize)> = None;
    let mut width: Option<(u32, usize)> = None;
    let mut seen_type: Option<usize> = None;
    let mut pos = 0;
    let map_line = loop {
        let Some(&(no, raw)) = lines.get(pos) else {
            return Err(ParseError::new(0, "the header has no 'map' line (expected it before the rows)"));
        };
        pos += 1;
        let mut words = raw.split_whitespace();
        let Some(key) = words.next() else { continue };
        let values: Vec<&str> = words.collect();
        match key.to_ascii_lowercase().as_str() {
            "map" if values.is_empty() => break no,
            "map" => return Err(ParseError::new(no, "the 'map' line must stand alone")),
            "type" => {
                if let Some(first) = seen_type {
                    return Err(ParseError::new(no, format!("duplicate 'type' line (first on line {first})")));
                }
                if values != ["octile"] {
                    return Err(ParseError::new(
                        no,
                        format!("unsupported map type '{}' (expected 'type octile')", values.join(" ")),
                    ));
                }
                seen_type = Some(no);
            }
            "height" => height = Some(header_size(no, "height", &values, height)?),
            "width" => width = Some(header_size(no, "width", &values, width)?),
            _ => {
                return Err(ParseError::new(
                    no,
                    format!("unexpected header line '{}' (expected 'type', 'height', 'width' or 'map')", raw.trim()),
                ));
            }
        }
    };
    let missing = |name| ParseError::new(map_line, format!("missing '{name}' line before 'map'"));
    let (h, h_line) = height.ok_or_else(|| missing("height"))?;
    let (w, w_line) = width.ok_or_else(|| missing("width"))?;
    let cells = w as u64 * h as u64;
    if cells > MAX_CELLS {
        return Err(ParseError::new(
            h_line.max(w_line),
            format!("a {w}x{h} map has {cells} cells, more than the limit of {MAX_CELLS}"),
        ));
    }
    let (w, h) = (w as usize, h as usize);
    let mut mask = Vec::with_capacity(w * h);
    for y in 0..h {
        let Some(&(no, raw)) = lines.get(pos + y) else {
            let last = lines.last().map_or(0, |l| l.0);
            return Err(too_few_rows(last, y, h));
        };
        let row = raw.trim_end_matches([' ', '\t']);
        if row.is_empty() && lines[pos + y..].iter().all(|l| l.1.trim().is_empty()) {
            return Err(too_few_rows(no, y, h));
        }
        let len = row.chars().count();
        for (col, ch) in row.chars().take(w).enumerate() {
            match ch {
                '.' | 'G' | 'S' => mask.push(true),
                '@' | 'O' | 'T' | 'W' => mask.push(false),
                _ => {
                    return Err(ParseError::new(
                        no,
                        format!(
                            "unexpected character {ch:?} at x={col}, y={y} (x and y from 0, as in \
                             .scen files; free: . G S; blocked: @ O T W)"
                        ),
                    ));
                }
            }
        }
        if len != w {
            let what = if len < w { "too short" } else { "too long" };
            return Err(ParseError::new(
                no,
                format!("row y={y} (from 0) is {what}: {len} characters but the header says width {w}"),
            ));
        }
    }
    if let Some(&(no, _)) = lines[pos + h..].iter().find(|l| !l.1.trim().is_empty()) {
        return Err(ParseError::new(
            no,
            format!("too many rows: text after the {h} rows the header announces (height {h})"),
        ));
    }
    Ok(Grid::from_mask(w as u32, h as u32, &mask))
}

fn too_few_rows(line: usize, found: usize, h: usize) -> ParseError {
    ParseError::new(line, format!("too few rows: the map ends after {found} rows but the header says height {h}"))
}

/// The value of a `height` / `width` header line, with the line it came from.
fn header_size(
    no: usize,
    name: &str,
    values: &[&str],
    previous: Option<(u32, usize)>,
) -> Result<(u32, usize), ParseError> {
    if let Some((_, first)) = previous {
        return Err(ParseError::new(no, format!("duplicate '{name}' line (first on line {first})")));
    }
    let [v] = values else {
        return Err(ParseError::new(no, format!("'{name}' needs exactly one value, found {}", values.len())));
    };
    let err = |what: String| Err(ParseError::new(no, format!("{name} {what}")));
    if v.is_empty() || !v.bytes().all(|b| b.is_ascii_digit()) {
        return err(format!("'{v}' is not a whole number"));
    }
    match v.parse::<u64>() {
        Ok(0) => err("is 0; a map needs at least one row and one column".to_string()),
        Ok(n) if n <= MAX_SIDE => Ok((n as u32, no)),
        _ => err(format!("{v} is larger than the limit of {MAX_SIDE}")),
    }
}

/// The grid as a MovingAI `.map` (`@` blocked, `.` free), readable by [`parse_map`].
pub fn write_map(grid: &Grid) -> String {
    format!("type octile\nheight {}\nwidth {}\nmap\n{}", grid.height(), grid.width(), grid.to_ascii())
}

// ---------------------------------------------------------------------------------------
// .scen

const FIELDS: [&str; 9] =
    ["bucket", "map", "map_width", "map_height", "start_x", "start_y", "goal_x", "goal_y", "optimal_length"];

/// One line of a `.scen` file: one agent's task. `x` is the column, `y` the row.
#[derive(Clone, Debug, PartialEq)]
pub struct ScenEntry {
    /// MovingAI's length bucket; the 10000agents files put the agent index here.
    pub bucket: u32,
    /// The map as written in the file (a bare name, or an absolute path).
    pub map: String,
    pub width: u32,
    pub height: u32,
    pub start: (u32, u32),
    pub goal: (u32, u32),
    /// The octile (8-connected) distance, or 0: never a 4-connected bound.
    pub optlen: f64,
    /// The 1-based line of the file this entry comes from.
    pub line: usize,
}

impl ScenEntry {
    /// The file name of the map field, without any directory.
    pub fn map_basename(&self) -> &str {
        basename(&self.map)
    }
}

/// The entries of a `.scen` file in file order; a K-agent instance is the first K.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Scenario {
    pub entries: Vec<ScenEntry>,
}

impl Scenario {
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// Whether every entry names the map `map_path_or_name`, compared by basename.
    pub fn map_basename_matches(&self, map_path_or_name: &str) -> bool {
        self.first_map_mismatch(map_path_or_name).is_none()
    }

    /// The first entry whose map has another basename than `map_path_or_name`.
    pub fn first_map_mismatch(&self, map_path_or_name: &str) -> Option<&ScenEntry> {
        let want = basename(map_path_or_name);
        self.entries.iter().find(|e| e.map_basename() != want)
    }
}

/// Reads a MovingAI `.scen` file; errors name the file.
pub fn read_scen(path: &Path) -> Result<Scenario, ParseError> {
    parse_scen(&read_text(path)?).map_err(|e| e.with_file(path))
}

/// Parses a `.scen`: a `version 1` header (`version 1.0` is accepted too), then one line
/// of 9 fields per agent, `bucket map map_width map_height start_x start_y goal_x goal_y
/// optimal_length`. Fields are tab-separated; a line without a 9-field tab split is split
/// on runs of whitespace instead. Blank lines are skipped.
pub fn parse_scen(text: &str) -> Result<Scenario, ParseError> {
    let mut lines = numbered_lines(text).filter(|l| !l.1.trim().is_empty());
    let Some((no, header)) = lines.next() else {
        return Err(ParseError::new(0, "the file is empty (expected a 'version 1' header)"));
    };
    let words: Vec<&str> = header.split_whitespace().collect();
    match words.as_slice() {
        ["version", v] if v.parse::<f64>() == Ok(1.0) => {}
        ["version", v @ ..] => {
            return Err(ParseError::new(
                no,
                format!("unsupported scenario version '{}' (expected 'version 1')", v.join(" ")),
            ));
        }
        _ => {
            let shown: String = header.trim().chars().take(40).collect();
            return Err(ParseError::new(no, format!("missing 'version 1' header, found '{shown}'")));
        }
    }
    let entries = lines.map(|(no, l)| parse_entry(no, l)).collect::<Result<_, _>>()?;
    Ok(Scenario { entries })
}

fn split_fields(line: &str) -> Vec<&str> {
    if line.contains('\t') {
        let fields: Vec<&str> = line.split('\t').map(str::trim).filter(|f| !f.is_empty()).collect();
        if fields.len() == FIELDS.len() {
            return fields;
        }
    }
    line.split_whitespace().collect()
}

fn parse_entry(no: usize, line: &str) -> Result<ScenEntry, ParseError> {
    let f = split_fields(line);
    if f.len() != FIELDS.len() {
        return Err(ParseError::new(no, format!("expected 9 fields ({}), found {}", FIELDS.join(" "), f.len())));
    }
    let uint = |i: usize| -> Result<u32, ParseError> {
        let s = f[i];
        s.parse::<u32>().map_err(|_| {
            let what = if s.strip_prefix('-').is_some_and(|d| d.parse::<u64>().is_ok()) {
                "is negative"
            } else if !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit()) {
                "is too large"
            } else {
                "is not a whole number"
            };
            ParseError::new(no, format!("field {} ({}) '{s}' {what}", i + 1, FIELDS[i]))
        })
    };
    let optlen = match f[8].parse::<f64>() {
        Ok(v) if v.is_finite() && v >= 0.0 => v,
        Ok(v) => {
            let what = if v < 0.0 { "is negative" } else { "is not a finite number" };
            return Err(ParseError::new(no, format!("field 9 (optimal_length) '{}' {what}", f[8])));
        }
        Err(_) => {
            return Err(ParseError::new(no, format!("field 9 (optimal_length) '{}' is not a number", f[8])));
        }
    };
    Ok(ScenEntry {
        bucket: uint(0)?,
        map: f[1].to_string(),
        width: uint(2)?,
        height: uint(3)?,
        start: (uint(4)?, uint(5)?),
        goal: (uint(6)?, uint(7)?),
        optlen,
        line: no,
    })
}

/// A `.scen` (`version 1`) for the given agents on `grid`, readable by [`parse_scen`].
///
/// `optimal_length` is the 4-connected BFS distance from start to goal written with 8
/// decimals (`0.00000000` if the goal is unreachable), and `bucket` is that distance
/// divided by 4, as MovingAI buckets lengths. Note that MovingAI's own files write the
/// octile distance in this field.
///
/// # Panics
/// If `starts` and `goals` differ in length, or `map_name` holds a tab or a line break.
pub fn write_scen(map_name: &str, grid: &Grid, starts: &[Cell], goals: &[Cell]) -> String {
    assert_eq!(starts.len(), goals.len(), "one goal per start");
    assert!(!map_name.contains(['\t', '\n', '\r']), "map name {map_name:?} breaks the format");
    let mut out = String::from("version 1\n");
    for (&s, &g) in starts.iter().zip(goals) {
        let d = bfs_distance(grid, s, g).unwrap_or(0);
        let ((sx, sy), (gx, gy)) = (grid.coords(s), grid.coords(g));
        out.push_str(&format!(
            "{}\t{map_name}\t{}\t{}\t{sx}\t{sy}\t{gx}\t{gy}\t{:.8}\n",
            d / 4,
            grid.width(),
            grid.height(),
            d as f64
        ));
    }
    out
}

/// 4-connected shortest distance from `from` to `to`, `None` if unreachable.
fn bfs_distance(grid: &Grid, from: Cell, to: Cell) -> Option<u64> {
    let mut dist = vec![u64::MAX; grid.num_cells()];
    let mut queue = VecDeque::from([from]);
    dist[from.idx()] = 0;
    while let Some(c) = queue.pop_front() {
        if c == to {
            return Some(dist[c.idx()]);
        }
        for n in grid.neighbors(c) {
            if dist[n.idx()] == u64::MAX {
                dist[n.idx()] = dist[c.idx()] + 1;
                queue.push_back(n);
            }
        }
    }
    None
}

// ---------------------------------------------------------------------------------------
// instances

/// Reads a map and a scenario and builds the instance of the scenario's first `k` agents.
///
/// The scenario must name this map (by basename) and its size on every line. The
/// instance is named `{scen stem} ({k} agents)` when the scenario's name starts with the
/// map's (as in `random-32-32-20-random-1`), else `{map stem}-{scen stem} ({k} agents)`;
/// its `map_file` is the map's file name.
pub fn load_instance(map_path: &Path, scen_path: &Path, k: usize) -> Result<Instance, LoadError> {
    let grid = Arc::new(read_map(map_path)?);
    let scen = read_scen(scen_path)?;
    let map_file =
        map_path.file_name().map_or_else(|| map_path.display().to_string(), |n| n.to_string_lossy().into_owned());
    instance_from_scenario(grid, &map_file, &scen, scen_path, k)
}

/// [`load_instance`] on an already parsed map and scenario (for sweeps over `k`).
/// `scen_path` is only used in names and error messages.
pub fn instance_from_scenario(
    grid: Arc<Grid>,
    map_file: &str,
    scen: &Scenario,
    scen_path: &Path,
    k: usize,
) -> Result<Instance, LoadError> {
    let instance_err = |line, error| LoadError::Instance { file: scen_path.into(), line, error };
    if k == 0 {
        return Err(instance_err(0, InstanceError::NoAgents));
    }
    if let Some(e) = scen.first_map_mismatch(map_file) {
        return Err(LoadError::MapMismatch {
            scen_file: scen_path.into(),
            line: e.line,
            scen_map: e.map.clone(),
            map_file: map_file.to_string(),
        });
    }
    let (w, h) = (grid.width(), grid.height());
    if let Some(e) = scen.entries.iter().find(|e| (e.width, e.height) != (w, h)) {
        return Err(LoadError::SizeMismatch {
            scen_file: scen_path.into(),
            line: e.line,
            scen_width: e.width,
            scen_height: e.height,
            map_file: map_file.to_string(),
            map_width: w,
            map_height: h,
        });
    }
    if k > scen.len() {
        let error = InstanceError::TooManyAgents { requested: k, available: scen.len() };
        return Err(instance_err(0, error));
    }
    let used = &scen.entries[..k];
    let starts: Vec<(u32, u32)> = used.iter().map(|e| e.start).collect();
    let goals: Vec<(u32, u32)> = used.iter().map(|e| e.goal).collect();
    let stem = |p: &Path| p.file_stem().map_or(String::new(), |s| s.to_string_lossy().into_owned());
    let (map_stem, scen_stem) = (stem(Path::new(map_file)), stem(scen_path));
    let name = if scen_stem.starts_with(&map_stem) {
        format!("{scen_stem} ({k} agents)")
    } else {
        format!("{map_stem}-{scen_stem} ({k} agents)")
    };
    Instance::from_coords(name, map_file, grid, &starts, &goals).map_err(|error| {
        let agent = match error {
            InstanceError::OutOfRange { agent, .. } | InstanceError::Blocked { agent, .. } => Some(agent),
            InstanceError::Duplicate { second, .. } => Some(second),
            _ => None,
        };
        instance_err(agent.map_or(0, |a| used[a].line), error)
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::instance::Endpoint;

    const GOOD: &str = "type octile\nheight 3\nwidth 4\nmap\n....\n.@T.\nGSOW\n";

    /// Parses `text` as a map, expects an error on `line` whose reason contains `needle`.
    fn check_map_err(text: &str, line: usize, needle: &str) {
        let e = parse_map(text).expect_err(text);
        assert_eq!(e.line, line, "line of {e} for {text:?}");
        assert!(e.reason.contains(needle), "{e:?} lacks {needle:?}");
    }

    fn check_scen_err(text: &str, line: usize, needle: &str) {
        let e = parse_scen(text).expect_err(text);
        assert_eq!(e.line, line, "line of {e} for {text:?}");
        assert!(e.reason.contains(needle), "{e:?} lacks {needle:?}");
    }

    #[test]
    fn parses_a_good_map_with_every_symbol() {
        let g = parse_map(GOOD).unwrap();
        assert_eq!((g.width(), g.height(), g.num_cells()), (4, 3, 8));
        assert!(g.is_free(0, 2) && g.is_free(1, 2), "G and S are free");
        assert!(!g.is_free(1, 1) && !g.is_free(2, 1), "@ and T are blocked");
        assert!(!g.is_free(2, 2) && !g.is_free(3, 2), "O and W are blocked");
    }

    #[test]
    fn tolerates_crlf_header_order_spaces_and_trailing_blank_lines() {
        let g = parse_map(&GOOD.replace('\n', "\r\n")).unwrap();
        assert_eq!(g, parse_map(GOOD).unwrap());
        let odd = "  width   4 \n\nheight 3\r\ntype  octile\nmap \n....  \n.@T.\nGSOW\n\n  \n";
        assert_eq!(parse_map(odd).unwrap(), g);
        let no_type = "height 1\nwidth 2\nmap\n.T";
        assert_eq!(parse_map(no_type).unwrap().num_cells(), 1);
    }

    #[test]
    fn rejects_malformed_maps_naming_line_and_reason() {
        let head = "type octile\nheight 2\nwidth 3\nmap\n";
        let rows = |r: &str| format!("{head}{r}");
        #[rustfmt::skip]
        let cases: &[(String, usize, &str)] = &[
            (rows("...\n.x.\n"), 6, "unexpected character 'x' at x=1, y=1 (x and y from 0"),
            ("height 1\nwidth 3\nmap\n. .\n".into(), 4, "unexpected character ' ' at x=1, y=0"),
            (rows("...\n..\n"), 6, "too short"),
            (rows("....\n...\n"), 5, "too long"),
            (rows("...\n"), 6, "too few rows"),
            (rows("..."), 5, "too few rows"),
            (rows("...\n\n\n"), 6, "too few rows"),
            (rows("...\n\n...\n"), 6, "too short"),
            (rows("...\n...\n...\n"), 7, "too many rows"),
            (rows("...\n...\n\n..\n"), 8, "too many rows"),
            ("".into(), 0, "empty"),
            (" \n\r\n".into(), 0, "empty"),
            ("type octile\nwidth 3\nmap\n...\n".into(), 3, "missing 'height'"),
            ("type octile\nheight 1\nmap\n...\n".into(), 3, "missing 'width'"),
            ("height 1\nwidth 3\n...\n".into(), 3, "unexpected header line '...'"),
            ("type octile\nheight 1\nwidth 3\n".into(), 0, "no 'map' line"),
            ("type octile\nheight x\nwidth 3\nmap\n".into(), 2, "'x' is not a whole number"),
            ("height -3\nwidth 3\nmap\n...\n".into(), 1, "'-3' is not a whole number"),
            ("height 0\nwidth 3\nmap\n".into(), 1, "height is 0"),
            ("height 1\nwidth 3 4\nmap\n".into(), 2, "exactly one value"),
            ("height 1\nheight 1\nwidth 3\nmap\n".into(), 2, "duplicate 'height'"),
            ("type grid\nheight 1\nwidth 3\nmap\n".into(), 1, "unsupported map type 'grid'"),
            ("height 70000\nwidth 3\nmap\n".into(), 1, "limit of 65536"),
            ("height 99999999999999999999\nwidth 3\nmap\n".into(), 1, "limit of 65536"),
            ("height 65536\nwidth 65536\nmap\n".into(), 2, "limit of 268435456"),
            ("height 1\nwidth 1\nmap extra\n".into(), 3, "stand alone"),
        ];
        for (text, line, needle) in cases {
            check_map_err(text, *line, needle);
        }
    }

    #[test]
    fn error_display_names_file_and_line() {
        let e = ParseError::new(3, "bad");
        assert_eq!(e.to_string(), "line 3: bad");
        assert_eq!(e.clone().with_file("a/b.map").to_string(), "a/b.map:3: bad");
        assert_eq!(ParseError::new(0, "gone").with_file("x.map").to_string(), "x.map: gone");
        let e = read_map(Path::new("/nonexistent/nothing.map")).unwrap_err();
        assert_eq!((e.line, e.file.as_deref()), (0, Some(Path::new("/nonexistent/nothing.map"))));
        assert!(e.to_string().starts_with("/nonexistent/nothing.map: cannot read"), "{e}");
    }

    const SCEN: &str = "version 1\n\
        3\tm.map\t4\t3\t0\t0\t3\t0\t3.00000000\n\
        0\t/abs/dir/m.map\t4\t3\t3\t0\t0\t0\t3\n";

    #[test]
    fn parses_good_scenarios() {
        let s = parse_scen(SCEN).unwrap();
        assert_eq!(s.len(), 2);
        let e = &s.entries[0];
        assert_eq!((e.bucket, e.map.as_str(), e.width, e.height), (3, "m.map", 4, 3));
        assert_eq!((e.start, e.goal, e.optlen, e.line), ((0, 0), (3, 0), 3.0, 2));
        assert_eq!(s.entries[1].map_basename(), "m.map");
        assert!(s.map_basename_matches("some/where/m.map") && s.map_basename_matches("m.map"));
        assert!(!s.map_basename_matches("n.map"));
        // runs of spaces, CRLF, blank lines, version 1.0
        let spaced = "version 1.0\r\n\r\n3  m.map 4   3 0 0 3 0 3.0\r\n";
        let t = parse_scen(spaced).unwrap();
        assert_eq!((t.entries[0].goal, t.entries[0].line), ((3, 0), 3));
        assert!(parse_scen("version 1\n").unwrap().is_empty());
        assert_eq!(basename(r"C:\maps\m.map"), "m.map");
    }

    #[test]
    fn rejects_malformed_scenarios_naming_line_and_field() {
        let v = "version 1\n";
        let ok = "0\tm.map\t4\t3\t0\t0\t3\t0\t3\n";
        let body = |l: &str| format!("{v}{ok}{l}\n");
        #[rustfmt::skip]
        let cases: &[(String, usize, &str)] = &[
            ("".into(), 0, "empty"),
            (ok.into(), 1, "missing 'version 1' header"),
            ("version 2\n".into(), 1, "unsupported scenario version '2'"),
            ("version\n".into(), 1, "unsupported scenario version"),
            (body("3\tm.map\t4\t3\t0\t0\t3\t0"), 3, "expected 9 fields"),
            (body("3\tm.map\t4\t3\t0\t0\t3\t0\t1\t1"), 3, "found 10"),
            (body("0\tm.map\t4\t3\t-1\t0\t3\t0\t3"), 3, "field 5 (start_x) '-1' is negative"),
            (body("x\tm.map\t4\t3\t0\t0\t3\t0\t3"), 3, "field 1 (bucket) 'x' is not"),
            (body("0\tm.map\t4\t3\t0\t0\t3\t2.5\t3"), 3, "field 8 (goal_y) '2.5' is not"),
            (body("0\tm.map\t4\t9999999999\t0\t0\t3\t0\t3"), 3, "field 4 (map_height)"),
            (body("0\tm.map\t4\t3\t0\t0\t3\t0\t-3"), 3, "field 9 (optimal_length) '-3' is neg"),
            (body("0\tm.map\t4\t3\t0\t0\t3\t0\tabc"), 3, "'abc' is not a number"),
            (body("0\tm.map\t4\t3\t0\t0\t3\t0\tinf"), 3, "not a finite number"),
        ];
        for (text, line, needle) in cases {
            check_scen_err(text, *line, needle);
        }
        let e = parse_scen(&body("0\tm.map\t4\t9999999999\t0\t0\t3\t0\t3")).unwrap_err();
        assert!(e.reason.ends_with("'9999999999' is too large"), "{e}");
    }

    fn tmp_files(tag: &str, map: &str, scen: &str) -> (PathBuf, PathBuf) {
        let dir = std::env::temp_dir().join(format!("mapf-core-movingai-{}/{tag}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let (m, s) = (dir.join("m.map"), dir.join("m-test.scen"));
        std::fs::write(&m, map).unwrap();
        std::fs::write(&s, scen).unwrap();
        (m, s)
    }

    #[test]
    fn load_instance_checks_map_size_agents_and_names_lines() {
        let (m, s) = tmp_files("ok", GOOD, SCEN);
        let i = load_instance(&m, &s, 2).unwrap();
        assert_eq!((i.name.as_str(), i.map_file.as_str()), ("m-test (2 agents)", "m.map"));
        assert_eq!(i.grid.coords(i.starts[1]), (3, 0));
        assert_eq!(i.grid.coords(i.goals[0]), (3, 0));
        assert_eq!(load_instance(&m, &s, 1).unwrap().num_agents(), 1);
        let e = load_instance(&m, &s, 0).unwrap_err();
        assert!(matches!(e, LoadError::Instance { error: InstanceError::NoAgents, line: 0, .. }));
        let e = load_instance(&m, &s, 3).unwrap_err();
        let too_many = InstanceError::TooManyAgents { requested: 3, available: 2 };
        assert!(matches!(&e, LoadError::Instance { error, .. } if *error == too_many), "{e}");

        let blocked = format!("{SCEN}0\tm.map\t4\t3\t1\t1\t0\t1\t1\n");
        let (m, s) = tmp_files("blocked", GOOD, &blocked);
        let e = load_instance(&m, &s, 3).unwrap_err();
        let want = InstanceError::Blocked { agent: 2, which: Endpoint::Start, x: 1, y: 1 };
        assert_eq!(e, LoadError::Instance { file: s.clone(), line: 4, error: want });
        assert!(e.to_string().ends_with("m-test.scen:4: agent 2: start (1,1) is on a blocked cell"), "{e}");

        let dup = format!("{SCEN}0\tm.map\t4\t3\t0\t1\t3\t0\t1\n");
        let (m, s) = tmp_files("dup", GOOD, &dup);
        let e = load_instance(&m, &s, 3).unwrap_err();
        assert!(matches!(e, LoadError::Instance { line: 4, error: InstanceError::Duplicate { .. }, .. }), "{e}");

        let other = SCEN.replace("/abs/dir/m.map", "other.map");
        let (m, s) = tmp_files("other", GOOD, &other);
        let e = load_instance(&m, &s, 1).unwrap_err();
        assert!(matches!(&e, LoadError::MapMismatch { line: 3, .. }), "{e}");
        assert!(e.to_string().contains("'other.map'") && e.to_string().contains("'m.map'"), "{e}");

        let size = SCEN.replace("\t4\t3\t3\t0", "\t5\t3\t3\t0");
        let (m, s) = tmp_files("size", GOOD, &size);
        let e = load_instance(&m, &s, 1).unwrap_err();
        assert!(matches!(e, LoadError::SizeMismatch { line: 3, scen_width: 5, map_width: 4, .. }), "{e}");

        let (m, s) = tmp_files("badmap", "height 1\nwidth 1\nmap\nx\n", SCEN);
        let e = load_instance(&m, &s, 1).unwrap_err();
        let LoadError::Parse(p) = &e else { panic!("{e}") };
        assert_eq!((p.line, p.file.as_deref()), (4, Some(m.as_path())), "{e}");
        std::fs::remove_dir_all(m.parent().unwrap().parent().unwrap()).unwrap();
    }

    #[test]
    fn written_files_parse_back() {
        let grid = crate::generate::random_map(23, 17, 0.3, 5).unwrap();
        let (starts, goals) = crate::generate::random_agents(&grid, 12, 5).unwrap();
        let text = write_map(&grid);
        assert_eq!(parse_map(&text).unwrap(), grid);
        let scen = parse_scen(&write_scen("r.map", &grid, &starts, &goals)).unwrap();
        assert_eq!(scen.len(), 12);
        let inst = instance_from_scenario(Arc::new(grid), "r.map", &scen, Path::new("r-1.scen"), 12).unwrap();
        assert_eq!((inst.starts, inst.goals), (starts, goals));
        assert_eq!(inst.name, "r-1 (12 agents)");
        // distances are 4-connected BFS lengths
        let line = Grid::from_ascii("....\n@@@.\n....");
        let (a, b) = (line.cell_at(0, 0).unwrap(), line.cell_at(0, 2).unwrap());
        let s = parse_scen(&write_scen("l.map", &line, &[a, b], &[b, b])).unwrap();
        assert_eq!((s.entries[0].optlen, s.entries[0].bucket), (8.0, 2));
        assert_eq!(s.entries[1].optlen, 0.0);
    }
}
