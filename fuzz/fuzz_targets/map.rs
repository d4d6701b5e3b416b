//! Fuzz target: the MovingAI `.map` parser (docs/design.md section 1).
//!
//! Any text either parses to a grid that the writer writes back to the same grid, or
//! fails with an error whose line lies inside the text. Nothing may panic.
#![no_main]

use libfuzzer_sys::fuzz_target;
use mapf_core::movingai::{MAX_CELLS, MAX_SIDE, parse_map, write_map};

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    match parse_map(&text) {
        Ok(grid) => {
            let (w, h) = (grid.width() as u64, grid.height() as u64);
            assert!((1..=MAX_SIDE).contains(&w) && (1..=MAX_SIDE).contains(&h) && w * h <= MAX_CELLS);
            assert!(grid.num_cells() as u64 <= w * h);
            let again = parse_map(&write_map(&grid)).expect("a written map parses");
            assert_eq!(again, grid, "write_map then parse_map changed the grid");
        }
        Err(e) => {
            let lines = text.split('\n').count();
            assert!(e.line <= lines, "error on line {} of a {lines}-line text: {e}", e.line);
            assert!(!e.reason.is_empty());
            let _ = e.with_file("fuzz.map").to_string();
        }
    }
});
