//! The plan packed for the page: the map as a bitmap in base64, each agent's path as
//! move codes (two moves a character) from its start up to its last move, and only the
//! rare jumps (a teleport, or a step off the map) as coordinates. A 4000-agent plan of
//! 480 timesteps is then about a third of a megabyte instead of the 20 MB the
//! coordinates would take as JSON text. Also the agents' colours, which the pictures
//! use too.

use super::plan::{Plan, Xy};
use serde_json::{Value, json};

/// The characters of the move codes: `CODES[6 * first + second]` holds two moves.
const CODES: &[u8; 36] = b"0123456789abcdefghijklmnopqrstuvwxyz";

/// A move: a wait, one of the four steps, or a jump to the next entry of the jumps.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
#[repr(u8)]
enum Move {
    Wait = 0,
    Right = 1,
    Left = 2,
    Down = 3,
    Up = 4,
    Jump = 5,
}

impl Move {
    fn between(from: Xy, to: Xy) -> Move {
        let dx = i64::from(to.0) - i64::from(from.0);
        let dy = i64::from(to.1) - i64::from(from.1);
        match (dx, dy) {
            (0, 0) => Move::Wait,
            (1, 0) => Move::Right,
            (-1, 0) => Move::Left,
            (0, 1) => Move::Down,
            (0, -1) => Move::Up,
            _ => Move::Jump,
        }
    }
}

/// How many colours the agents take in turn (agent `a` has colour `a % COLORS`).
pub const COLORS: usize = 24;

/// The agents' colours: saturated hues a golden angle apart, in three lightnesses, none
/// near the red of the violation marks.
pub fn palette() -> Vec<[u8; 3]> {
    let mut out = Vec::with_capacity(COLORS);
    let mut hue = 40.0_f64;
    while out.len() < COLORS {
        if (25.0..335.0).contains(&hue) {
            let lightness = [0.42, 0.55, 0.34][out.len() % 3];
            out.push(hsl(hue, 0.75, lightness));
        }
        hue = (hue + 137.508) % 360.0;
    }
    out
}

/// `hsl(h, s, l)` as 8-bit RGB (h in degrees, s and l from 0 to 1).
fn hsl(h: f64, s: f64, l: f64) -> [u8; 3] {
    let c = (1.0 - (2.0 * l - 1.0).abs()) * s;
    let x = c * (1.0 - ((h / 60.0) % 2.0 - 1.0).abs());
    let (r, g, b) = match (h / 60.0) as u32 {
        0 => (c, x, 0.0),
        1 => (x, c, 0.0),
        2 => (0.0, c, x),
        3 => (0.0, x, c),
        4 => (x, 0.0, c),
        _ => (c, 0.0, x),
    };
    let m = l - c / 2.0;
    [r, g, b].map(|v| ((v + m) * 255.0).round().clamp(0.0, 255.0) as u8)
}

/// `#rrggbb`.
pub fn hex([r, g, b]: [u8; 3]) -> String {
    format!("#{r:02x}{g:02x}{b:02x}")
}

/// Standard base64 with padding.
fn base64(bytes: &[u8]) -> String {
    const ALPHABET: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for chunk in bytes.chunks(3) {
        let word = chunk.iter().enumerate().fold(0u32, |w, (i, &b)| w | u32::from(b) << (16 - 8 * i));
        for i in 0..4 {
            let c = if i <= chunk.len() { ALPHABET[(word >> (18 - 6 * i) & 63) as usize] } else { b'=' };
            out.push(char::from(c));
        }
    }
    out
}

/// The blocked cells, row-major, one bit each (bit `i % 8` of byte `i / 8`), in base64.
fn map_bits(plan: &Plan) -> String {
    let (w, h) = (plan.grid.width(), plan.grid.height());
    let mut bits = vec![0u8; (w as usize * h as usize).div_ceil(8)];
    for y in 0..h {
        for x in 0..w {
            if !plan.grid.is_free(x, y) {
                let i = y as usize * w as usize + x as usize;
                bits[i / 8] |= 1 << (i % 8);
            }
        }
    }
    base64(&bits)
}

/// Agent `agent`'s moves from t = 1 to its last move, two a character (an odd count
/// ends with a wait, which changes nothing), and its jumps as `[agent, t, x, y]`.
fn moves(plan: &Plan, agent: usize, jumps: &mut Vec<[u64; 4]>) -> String {
    let end = plan.last_move(agent);
    let codes: Vec<Move> = (1..=end)
        .map(|t| {
            let (from, to) = (plan.at(agent, t - 1), plan.at(agent, t));
            let m = Move::between(from, to);
            if m == Move::Jump {
                jumps.push([agent as u64, t as u64, u64::from(to.0), u64::from(to.1)]);
            }
            m
        })
        .collect();
    codes
        .chunks(2)
        .map(|pair| {
            let second = pair.get(1).copied().unwrap_or(Move::Wait);
            char::from(CODES[6 * pair[0] as usize + second as usize])
        })
        .collect()
}

/// Everything the page reads, as one JSON value.
pub fn data(plan: &Plan) -> Value {
    let n = plan.agents();
    let flat = |list: &[Xy]| list.iter().flat_map(|&(x, y)| [x, y]).collect::<Vec<u32>>();
    let mut jumps = Vec::new();
    let moves: Vec<String> = (0..n).map(|a| moves(plan, a, &mut jumps)).collect();
    // The file's first timestep is where the moves start from (a wrong start is a
    // violation, drawn where the file puts the agent).
    let first: Vec<Xy> = (0..n).map(|a| plan.at(a, 0)).collect();
    let marks: Vec<Value> = plan
        .marks
        .iter()
        .map(|m| json!({"t": m.t, "kind": m.kind, "agents": m.agents, "cells": flat(&m.cells), "text": m.text}))
        .collect();
    json!({
        "name": plan.name,
        "width": plan.grid.width(),
        "height": plan.grid.height(),
        "map": map_bits(plan),
        "agents": n,
        "steps": plan.steps.len(),
        "first": flat(&first),
        "starts": flat(&plan.starts),
        "goals": flat(&plan.goals),
        "arrivals": plan.arrivals.iter().map(|a| a.map_or(-1, |t| t as i64)).collect::<Vec<i64>>(),
        "moves": moves,
        "jumps": jumps.concat(),
        "colors": palette().into_iter().map(hex).collect::<Vec<String>>(),
        "marks": marks,
        "notes": plan.notes,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_matches_the_standard_examples() {
        let cases = [("", ""), ("f", "Zg=="), ("fo", "Zm8="), ("foo", "Zm9v"), ("foobar", "Zm9vYmFy")];
        for (text, coded) in cases {
            assert_eq!(base64(text.as_bytes()), coded, "{text:?}");
        }
    }

    #[test]
    fn moves_are_named_by_their_step() {
        let cases = [((3, 3), Move::Wait), ((4, 3), Move::Right), ((2, 3), Move::Left)];
        for (to, m) in cases.into_iter().chain([((3, 4), Move::Down), ((3, 2), Move::Up), ((5, 3), Move::Jump)]) {
            assert_eq!(Move::between((3, 3), to), m, "{to:?}");
        }
        assert_eq!(Move::between((0, 0), (u32::MAX, 0)), Move::Jump);
    }

    #[test]
    fn the_palette_is_distinct_and_far_from_the_marks_red() {
        let colors = palette();
        assert_eq!(colors.len(), COLORS);
        for (i, c) in colors.iter().enumerate() {
            assert!(!colors[..i].contains(c), "colour {i} repeats");
            let red = c[0] > 180 && c[1] < 80 && c[2] < 80;
            assert!(!red, "colour {i} {c:?} looks like a mark");
        }
        assert_eq!(hsl(120.0, 1.0, 0.5), [0, 255, 0]);
        assert_eq!(hex([255, 0, 16]), "#ff0010");
    }
}
