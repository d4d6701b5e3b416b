//! The `.png` and `.svg` outputs: a still picture of chosen timesteps, one panel each,
//! side by side, for figures. Each panel shows the map, the goals (outlined in their
//! agent's colour), every agent's path from that timestep on as a trail, the agents at
//! it, and the marks of the violations that happen at it. Drawn with plotters and the
//! embedded DejaVu Sans, as the sweep reports are (xtask's `sweep::plot`), so a picture
//! looks the same on a machine without fonts.
//!
//! Layout, in pixels: panels of `width * cell` by `height * cell`, `MARGIN` apart and
//! from the edges, under a title band of `TITLE` pixels.

use super::pack;
use super::plan::Plan;
use anyhow::{Result, anyhow};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::sync::OnceLock;

const MARGIN: u32 = 12;
const TITLE: u32 = 26;
const FONT: &str = "sans-serif";
const BACKGROUND: RGBColor = RGBColor(232, 232, 232);
const FREE: RGBColor = RGBColor(255, 255, 255);
const BLOCKED: RGBColor = RGBColor(60, 60, 60);
const MARK: RGBColor = RGBColor(224, 0, 0);

/// A picture of `plan` at some timesteps.
#[derive(Debug)]
pub struct Picture<'a> {
    plan: &'a Plan,
    times: &'a [usize],
    /// Pixels a cell.
    pub cell: u32,
    colors: Vec<RGBColor>,
}

impl<'a> Picture<'a> {
    /// `cell` pixels a cell, or by default as many (1 to 24) as fit about 1600 x 1000.
    pub fn new(plan: &'a Plan, times: &'a [usize], cell: Option<u32>) -> Picture<'a> {
        let (w, h) = (plan.grid.width(), plan.grid.height());
        let panels = times.len().max(1) as u32;
        let cell = cell.unwrap_or_else(|| (1600 / (panels * w).max(1)).min(1000 / h.max(1)).clamp(1, 24));
        let colors = pack::palette().into_iter().map(|[r, g, b]| RGBColor(r, g, b)).collect();
        Picture { plan, times, cell, colors }
    }

    /// The picture's size in pixels.
    pub fn size(&self) -> (u32, u32) {
        let (w, h) = (self.plan.grid.width() * self.cell, self.plan.grid.height() * self.cell);
        let n = self.times.len() as u32;
        (n * w + (n + 1) * MARGIN, h + TITLE + 2 * MARGIN)
    }

    pub fn png(&self) -> Result<Vec<u8>> {
        ensure_font()?;
        let (w, h) = self.size();
        let mut pixels = vec![0u8; w as usize * h as usize * 3];
        {
            let root = BitMapBackend::with_buffer(&mut pixels, (w, h)).into_drawing_area();
            self.draw(&root).map_err(|e| anyhow!("cannot draw the picture: {e}"))?;
            root.present().map_err(|e| anyhow!("cannot draw the picture: {e}"))?;
        }
        let mut out = Vec::new();
        let mut encoder = png::Encoder::new(&mut out, w, h);
        encoder.set_color(png::ColorType::Rgb);
        encoder.set_depth(png::BitDepth::Eight);
        encoder.set_compression(png::Compression::Best);
        encoder.set_adaptive_filter(png::AdaptiveFilterType::Adaptive);
        let mut writer = encoder.write_header()?;
        writer.write_image_data(&pixels)?;
        writer.finish()?;
        Ok(out)
    }

    pub fn svg(&self) -> Result<String> {
        ensure_font()?;
        let mut out = String::new();
        {
            let root = SVGBackend::with_string(&mut out, self.size()).into_drawing_area();
            self.draw(&root).map_err(|e| anyhow!("cannot draw the picture: {e}"))?;
            root.present().map_err(|e| anyhow!("cannot draw the picture: {e}"))?;
        }
        Ok(out)
    }

    fn color(&self, agent: usize) -> RGBColor {
        self.colors[agent % self.colors.len()]
    }

    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
    ) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
        root.fill(&BACKGROUND)?;
        let w = self.plan.grid.width();
        for (k, &t) in self.times.iter().enumerate() {
            let x0 = (MARGIN + k as u32 * (w * self.cell + MARGIN)) as i32;
            let y0 = (MARGIN + TITLE) as i32;
            let title = TextStyle::from((FONT, 18).into_font()).color(&BLACK);
            root.draw_text(&format!("t = {t}"), &title, (x0, MARGIN as i32))?;
            self.panel(root, (x0, y0), t)?;
        }
        Ok(())
    }

    /// One panel with its map's top left corner at `origin`.
    fn panel<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        (x0, y0): (i32, i32),
        t: usize,
    ) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
        let plan = self.plan;
        let (w, h) = (plan.grid.width(), plan.grid.height());
        let c = self.cell as i32;
        let corner = |x: u32, y: u32| (x0 + x as i32 * c, y0 + y as i32 * c);
        let centre = |(x, y): (u32, u32)| (x0 + x as i32 * c + c / 2, y0 + y as i32 * c + c / 2);
        let on_map = |(x, y): (u32, u32)| x < w && y < h;
        root.draw(&Rectangle::new([corner(0, 0), corner(w, h)], FREE.filled()))?;
        // Blocked cells as one rectangle a run of a row.
        for y in 0..h {
            let mut x = 0;
            while x < w {
                if plan.grid.is_free(x, y) {
                    x += 1;
                    continue;
                }
                let start = x;
                while x < w && !plan.grid.is_free(x, y) {
                    x += 1;
                }
                root.draw(&Rectangle::new([corner(start, y), corner(x, y + 1)], BLOCKED.filled()))?;
            }
        }
        let line = (c / 8).max(1) as u32;
        for (a, &goal) in plan.goals.iter().enumerate() {
            let (gx, gy) = corner(goal.0, goal.1);
            let color = self.color(a);
            if c >= 4 {
                let inner = [
                    (gx + line as i32 / 2, gy + line as i32 / 2),
                    (gx + c - 1 - line as i32 / 2, gy + c - 1 - line as i32 / 2),
                ];
                root.draw(&Rectangle::new(inner, color.stroke_width(line)))?;
            } else {
                root.draw(&Rectangle::new([(gx, gy), (gx + c, gy + c)], color.mix(0.35).filled()))?;
            }
        }
        let trail = (c / 8).max(1) as u32;
        for a in 0..plan.agents() {
            let end = plan.last_move(a);
            if end > t {
                let points: Vec<(i32, i32)> =
                    (t..=end).map(|s| plan.at(a, s)).filter(|&p| on_map(p)).map(centre).collect();
                root.draw(&PathElement::new(points, self.color(a).mix(0.6).stroke_width(trail)))?;
            }
        }
        let inset = if c >= 3 { (c as f64 * 0.12).round() as i32 } else { 0 };
        for a in 0..plan.agents() {
            let p = plan.at(a, t);
            if on_map(p) {
                let (x, y) = corner(p.0, p.1);
                root.draw(&Rectangle::new(
                    [(x + inset, y + inset), (x + c - inset, y + c - inset)],
                    self.color(a).filled(),
                ))?;
            }
        }
        let radius = ((c as f64 * 0.8).round() as i32).max(6);
        for m in plan.marks.iter().filter(|m| m.t == t) {
            for &p in m.cells.iter().filter(|&&p| on_map(p)) {
                root.draw(&Circle::new(centre(p), radius, MARK.stroke_width((c as u32 / 6).max(2))))?;
            }
        }
        Ok(())
    }
}

/// Registers the embedded DejaVu Sans as [`FONT`], once per process.
fn ensure_font() -> Result<()> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED
        .get_or_init(|| plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular()).is_ok());
    if ok { Ok(()) } else { Err(anyhow!("the embedded DejaVu Sans font could not be loaded")) }
}
