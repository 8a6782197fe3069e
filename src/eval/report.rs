//! The evaluation's files: `results.md` (one table per course kind: rows are the swept
//! value, columns the policies, cells the success rate), `results.csv` (one line per cell),
//! `results.json` (config, every cell and every episode) and `heatmap.png` (the paper's
//! figure: one panel per course kind, success rate coloured from red to green).

use std::path::Path;

use image::RgbImage;
use serde::Serialize;

use super::table::{Cell, EvalConfig, Table};
use crate::courses::{value_text, CourseKind};
use crate::export::Staging;
use crate::preview::draw::{draw_text, fill_rect, frame, ramp, text_width, write_png, Colour, INK};
use crate::Result;

/// The files [`write()`] creates, in order.
pub const FILES: [&str; 4] = ["results.md", "results.csv", "results.json", "heatmap.png"];

/// What a course kind's value means, for table headings.
pub fn value_meaning(kind: CourseKind, cfg: &EvalConfig) -> String {
    match kind {
        CourseKind::Overhanging => "overhang clearance above the ground, m".into(),
        CourseKind::Obstacle => "obstacle height, m".into(),
        CourseKind::Combined => format!(
            "overhang clearance above the {} m obstacle's top, m",
            cfg.courses.combined_obstacle_height
        ),
    }
}

fn kind_title(kind: CourseKind) -> &'static str {
    match kind {
        CourseKind::Overhanging => "Overhanging",
        CourseKind::Obstacle => "Obstacle",
        CourseKind::Combined => "Combined",
    }
}

fn kinds(table: &Table) -> Vec<CourseKind> {
    CourseKind::ALL
        .into_iter()
        .filter(|&k| !table.courses_of(k).is_empty())
        .collect()
}

fn percent(cell: &Cell) -> String {
    format!("{:.0} %", cell.success_rate * 100.0)
}

/// The Markdown report.
pub fn markdown(table: &Table, cfg: &EvalConfig) -> String {
    let mut s = String::from("# Success rates\n\n");
    s += &format!(
        "{} trials per cell, seed {}; success = trunk centre within {} m of the goal {} m away \
         within {} s, without falling. Policy rate {} Hz.\n",
        table.trials,
        table.seed,
        cfg.episode.goal_radius,
        cfg.courses.distance,
        cfg.episode.time_limit,
        cfg.episode.policy_rate
    );
    for kind in kinds(table) {
        s += &format!(
            "\n## {}\n\nRows: {}.\n\n",
            kind_title(kind),
            value_meaning(kind, cfg)
        );
        s += "| value |";
        for p in &table.policies {
            s += &format!(" {p} |");
        }
        s += "\n| ---: |";
        s += &" ---: |".repeat(table.policies.len());
        s += "\n";
        for c in table.courses_of(kind) {
            s += &format!("| {} |", value_text(table.courses[c].value));
            for p in 0..table.policies.len() {
                s += &format!(" {} |", percent(table.cell(c, p)));
            }
            s += "\n";
        }
    }
    s
}

/// The CSV report: a header and one line per cell.
pub fn csv(table: &Table) -> String {
    let mut s = String::from(
        "kind,value,background,course,policy,trials,successes,success_rate,mean_success_time,\
         mean_progress,falls,trunk_contacts\n",
    );
    for cell in &table.cells {
        let c = &table.courses[cell.course];
        let quote = |x: &str| {
            if x.contains([',', '"', '\n']) {
                format!("\"{}\"", x.replace('"', "\"\""))
            } else {
                x.to_string()
            }
        };
        s += &format!(
            "{},{},{},{},{},{},{},{},{},{:.4},{},{}\n",
            c.kind,
            value_text(c.value),
            c.background,
            quote(&c.name()),
            quote(&table.policies[cell.policy]),
            table.trials,
            cell.successes,
            cell.success_rate,
            cell.mean_success_time
                .map_or(String::new(), |t| format!("{t:.3}")),
            cell.mean_progress,
            cell.falls,
            cell.trunk_contacts
        );
    }
    s
}

#[derive(Serialize)]
struct JsonReport<'a> {
    schema: &'static str,
    version: &'static str,
    config: &'a EvalConfig,
    #[serde(flatten)]
    table: &'a Table,
}

/// The JSON report: the config, every cell and every episode.
pub fn json(table: &Table, cfg: &EvalConfig) -> String {
    let report = JsonReport {
        schema: "terraingen.eval/1",
        version: env!("CARGO_PKG_VERSION"),
        config: cfg,
        table,
    };
    serde_json::to_string_pretty(&report).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"))
}

const SCALE: u32 = 2;
const CELL_W: u32 = 92;
const CELL_H: u32 = 26;
const PAD: u32 = 16;
const LINE: u32 = 9 * SCALE + 6;
const WHITE: Colour = [255.0, 255.0, 255.0];

/// Success rate 0 → red, 0.5 → yellow, 1 → green.
fn rate_colour(rate: f64) -> Colour {
    ramp(
        &[
            (0.0, [200.0, 40.0, 40.0]),
            (0.5, [240.0, 200.0, 60.0]),
            (1.0, [50.0, 160.0, 80.0]),
        ],
        rate as f32,
    )
}

fn short(policy: &str) -> String {
    let s = policy.strip_prefix("builtin:").unwrap_or(policy);
    let s = Path::new(s)
        .file_stem()
        .map_or(s.to_string(), |f| f.to_string_lossy().into_owned());
    if s.chars().count() > 7 {
        s.chars().take(6).chain(['~']).collect()
    } else {
        s
    }
}

/// The heatmap: one panel per course kind side by side, rows = value (largest on top),
/// columns = policies, each cell coloured by its success rate and labelled in percent.
pub fn heatmap(table: &Table, cfg: &EvalConfig) -> RgbImage {
    let kinds = kinds(table);
    let np = table.policies.len() as u32;
    let label_w = text_width("0.00", SCALE) + 10;
    let panel_w = label_w + np * CELL_W;
    let rows = kinds
        .iter()
        .map(|&k| table.courses_of(k).len() as u32)
        .max()
        .unwrap_or(0);
    let legend_h = LINE * 2;
    let w = PAD + kinds.len() as u32 * (panel_w + PAD);
    let h = PAD + LINE * 3 + rows * CELL_H + PAD + legend_h + PAD;
    let mut img = RgbImage::from_pixel(w.max(200), h, image::Rgb([255, 255, 255]));
    for (i, &kind) in kinds.iter().enumerate() {
        let x0 = (PAD + i as u32 * (panel_w + PAD)) as i64;
        let mut y = PAD as i64;
        draw_text(&mut img, x0, y, kind_title(kind), SCALE, INK);
        y += LINE as i64;
        let unit = match kind {
            CourseKind::Obstacle => "height (m)",
            _ => "clearance (m)",
        };
        draw_text(&mut img, x0, y, unit, SCALE, INK);
        y += LINE as i64;
        for p in 0..np {
            let name = short(&table.policies[p as usize]);
            let cx = x0 + (label_w + p * CELL_W) as i64;
            let tx = cx + (CELL_W as i64 - text_width(&name, SCALE) as i64) / 2;
            draw_text(&mut img, tx, y, &name, SCALE, INK);
        }
        y += LINE as i64;
        let mut courses = table.courses_of(kind);
        courses.reverse();
        for (r, &c) in courses.iter().enumerate() {
            let cy = y + (r as u32 * CELL_H) as i64;
            let ty = cy + (CELL_H as i64 - 7 * SCALE as i64) / 2;
            draw_text(
                &mut img,
                x0,
                ty,
                &value_text(table.courses[c].value),
                SCALE,
                INK,
            );
            for p in 0..np {
                let cell = table.cell(c, p as usize);
                let cx = x0 + (label_w + p * CELL_W) as i64;
                fill_rect(
                    &mut img,
                    cx,
                    cy,
                    CELL_W as i64,
                    CELL_H as i64,
                    rate_colour(cell.success_rate),
                );
                frame(&mut img, cx, cy, CELL_W as i64, CELL_H as i64, 1, WHITE);
                let t = format!("{:.0}", cell.success_rate * 100.0);
                let tx = cx + (CELL_W as i64 - text_width(&t, SCALE) as i64) / 2;
                draw_text(&mut img, tx, ty, &t, SCALE, INK);
            }
        }
    }
    // legend: the colour ramp from 0 to 100 %
    let ly = (PAD + LINE * 3 + rows * CELL_H + PAD) as i64;
    let lx = PAD as i64;
    draw_text(&mut img, lx, ly, "success rate, percent:  0", SCALE, INK);
    let bx = lx + text_width("success rate, percent:  0 ", SCALE) as i64;
    let bar = 200;
    for k in 0..bar {
        let c = rate_colour(k as f64 / (bar - 1) as f64);
        fill_rect(&mut img, bx + k, ly, 1, 7 * SCALE as i64, c);
    }
    draw_text(&mut img, bx + bar + 6, ly, "100", SCALE, INK);
    let note = format!(
        "{} trials per cell, goal {} m away within {} s",
        table.trials, cfg.courses.distance, cfg.episode.time_limit
    );
    draw_text(&mut img, lx, ly + LINE as i64, &note, SCALE, INK);
    img
}

/// Writes [`FILES`] into `dir` (created if missing), all or nothing; returns each file's
/// name and size.
pub fn write(table: &Table, cfg: &EvalConfig, dir: &Path) -> Result<Vec<(String, u64)>> {
    std::fs::create_dir_all(dir).map_err(|cause| crate::Error::Write {
        path: dir.to_path_buf(),
        cause,
    })?;
    let mut staging = Staging::default();
    let md = markdown(table, cfg);
    let csv = csv(table);
    let json = json(table, cfg);
    let png = heatmap(table, cfg);
    let mut sizes = Vec::new();
    for (name, bytes) in [
        (FILES[0], md.as_bytes()),
        (FILES[1], csv.as_bytes()),
        (FILES[2], json.as_bytes()),
    ] {
        let n = staging.stage(dir.join(name), |w| w.write_all(bytes))?;
        sizes.push((name.to_string(), n));
    }
    let n = staging.stage(dir.join(FILES[3]), |w| write_png(w, &png))?;
    sizes.push((FILES[3].to_string(), n));
    staging.commit()?;
    Ok(sizes)
}
