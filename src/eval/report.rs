//! The evaluation's files: `results.md` (one table per course kind: rows are the swept
//! value, columns the policies, cells the success rate), `results.csv` (one line per cell),
//! `results.json` (config, every cell and every episode) and `heatmap.png` (the paper's
//! figure: one panel per course kind, success rate coloured from red to green).

use std::path::Path;

use image::RgbImage;
use serde::Serialize;

use super::table::{Cell, EvalConfig, Table};
use crate::atomic::Staging;
use crate::courses::{value_text, Background, CourseKind};
use crate::preview::draw::{
    count, draw_text, fill_rect, frame, line_height, ramp, text_width, wrap, write_png, Colour, INK,
};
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
        k => k.value_meaning(&cfg.courses),
    }
}

fn kind_title(kind: CourseKind) -> &'static str {
    match kind {
        CourseKind::Overhanging => "Overhanging",
        CourseKind::Obstacle => "Obstacle",
        CourseKind::Combined => "Combined",
        k => k.title(),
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
        "{} per cell, seed {}; success = trunk centre within {} m of the goal {} m away \
         within {} s, without falling. Policy rate {} Hz. Background: {}.\n",
        count(table.trials, "trial", "trials"),
        table.seed,
        cfg.episode.goal_radius,
        cfg.courses.distance,
        cfg.episode.time_limit,
        cfg.episode.policy_rate,
        backgrounds(table)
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
/// Narrowest panel, pixels: room for the wrapped value meaning.
const MIN_PANEL_W: u32 = 260;
/// Length of the legend's colour bar, pixels.
const LEGEND_BAR: u32 = 200;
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

/// A policy's column heading: a built-in policy by its full name (`builtin:high`), a file by
/// its stem (`student` for `models/student.onnx`).
fn policy_label(policy: &str) -> String {
    if policy.starts_with("builtin:") {
        return policy.to_string();
    }
    Path::new(policy)
        .file_stem()
        .map_or(policy.to_string(), |f| f.to_string_lossy().into_owned())
}

/// What a panel's rows are, with the unit: a short form of [`value_meaning`].
fn row_meaning(kind: CourseKind, cfg: &EvalConfig) -> String {
    match kind {
        CourseKind::Overhanging => "clearance (m) above the ground".into(),
        CourseKind::Obstacle => "obstacle height (m)".into(),
        CourseKind::Combined => format!(
            "clearance (m) above the top of the {} m obstacle",
            cfg.courses.combined_obstacle_height
        ),
        k => k.value_meaning(&cfg.courses),
    }
}

/// The grounds of the table's courses: `flat`, `rough (seed 3)`, or several joined by `, `.
fn backgrounds(table: &Table) -> String {
    let mut seen: Vec<(Background, Option<u64>)> = Vec::new();
    for c in &table.courses {
        let key = match c.background {
            Background::Flat => (Background::Flat, None),
            Background::Rough => (Background::Rough, Some(c.seed)),
        };
        if !seen.contains(&key) {
            seen.push(key);
        }
    }
    let names: Vec<String> = seen
        .iter()
        .map(|(b, seed)| match seed {
            Some(s) => format!("{b} (seed {s})"),
            None => b.to_string(),
        })
        .collect();
    names.join(", ")
}

/// A line of text on the heatmap.
#[derive(Debug, Clone, PartialEq)]
struct Label {
    x: i64,
    y: i64,
    text: String,
}

/// The heatmap's geometry: every cell's rectangle and colour, and every text.
struct Heatmap {
    width: u32,
    height: u32,
    cells: Vec<(i64, i64, u32, Colour)>,
    legend_bar: (i64, i64),
    labels: Vec<Label>,
}

/// Lays out the heatmap: one panel per course kind side by side, each as wide as its
/// columns (all as wide as the longest policy name needs) or [`MIN_PANEL_W`]; the footer lines
/// set the width if they are wider. Nothing is drawn outside the image.
fn heatmap_layout(table: &Table, cfg: &EvalConfig) -> Heatmap {
    let kinds = kinds(table);
    let names: Vec<String> = table.policies.iter().map(|p| policy_label(p)).collect();
    // every column as wide as the longest name, so cells compare by area
    let w = names
        .iter()
        .map(|n| text_width(n, SCALE) + 12)
        .fold(CELL_W, u32::max);
    let col_w = vec![w; names.len()];
    let label_w = text_width("0.000", SCALE) + 10;
    let cells_w = label_w + col_w.iter().sum::<u32>();
    let panel_w = cells_w.max(MIN_PANEL_W);
    let heads: Vec<Vec<String>> = kinds
        .iter()
        .map(|&k| {
            let mut lines = vec![kind_title(k).to_string()];
            lines.extend(wrap(&row_meaning(k, cfg), SCALE, panel_w));
            lines
        })
        .collect();
    let head_lines = heads.iter().map(Vec::len).max().unwrap_or(1) as u32;
    let rows = kinds
        .iter()
        .map(|&k| table.courses_of(k).len() as u32)
        .max()
        .unwrap_or(0);
    let mut labels = Vec::new();
    let mut cells = Vec::new();
    let grid_y = (PAD + LINE * (head_lines + 1)) as i64;
    for (i, &kind) in kinds.iter().enumerate() {
        let x0 = (PAD + i as u32 * (panel_w + PAD)) as i64;
        for (l, text) in heads[i].iter().enumerate() {
            labels.push(Label {
                x: x0,
                y: (PAD + l as u32 * LINE) as i64,
                text: text.clone(),
            });
        }
        let mut cx = x0 + label_w as i64;
        let mut col_x = Vec::new();
        for (name, &w) in names.iter().zip(&col_w) {
            labels.push(Label {
                x: cx + (w as i64 - text_width(name, SCALE) as i64) / 2,
                y: grid_y - LINE as i64,
                text: name.clone(),
            });
            col_x.push(cx);
            cx += w as i64;
        }
        let mut courses = table.courses_of(kind);
        courses.reverse();
        for (r, &c) in courses.iter().enumerate() {
            let cy = grid_y + (r as u32 * CELL_H) as i64;
            let ty = cy + (CELL_H as i64 - 7 * SCALE as i64) / 2;
            labels.push(Label {
                x: x0,
                y: ty,
                text: value_text(table.courses[c].value),
            });
            for (p, (&x, &w)) in col_x.iter().zip(&col_w).enumerate() {
                let cell = table.cell(c, p);
                cells.push((x, cy, w, rate_colour(cell.success_rate)));
                let t = format!("{:.0}", cell.success_rate * 100.0);
                labels.push(Label {
                    x: x + (w as i64 - text_width(&t, SCALE) as i64) / 2,
                    y: ty,
                    text: t,
                });
            }
        }
    }
    // footer: the colour ramp from 0 to 100 %, then what a cell is
    let ly = grid_y + (rows * CELL_H + PAD) as i64;
    let lx = PAD as i64;
    let lead = "success rate, percent:  0";
    let bx = lx + text_width(&format!("{lead} "), SCALE) as i64;
    labels.push(Label {
        x: lx,
        y: ly,
        text: lead.into(),
    });
    labels.push(Label {
        x: bx + LEGEND_BAR as i64 + 6,
        y: ly,
        text: "100".into(),
    });
    let notes = [
        format!(
            "{} per cell, goal {} m away within {} s",
            count(table.trials, "trial", "trials"),
            cfg.courses.distance,
            cfg.episode.time_limit
        ),
        format!("background: {}", backgrounds(table)),
    ];
    for (k, note) in notes.into_iter().enumerate() {
        labels.push(Label {
            x: lx,
            y: ly + ((k as u32 + 1) * LINE) as i64,
            text: note,
        });
    }
    let panels_w = PAD + kinds.len() as u32 * (panel_w + PAD);
    let text_w = labels
        .iter()
        .map(|l| (l.x.max(0) as u32).saturating_add(text_width(&l.text, SCALE)))
        .max()
        .unwrap_or(0);
    let width = panels_w.max(text_w + PAD).max(200);
    let height = ly as u32 + 2 * LINE + line_height(SCALE) + PAD;
    Heatmap {
        width,
        height,
        cells,
        legend_bar: (bx, ly),
        labels,
    }
}

/// The heatmap: one panel per course kind side by side, rows = value (largest on top),
/// columns = policies (full names), each cell coloured by its success rate and labelled in
/// percent; below, the colour scale, the trials per cell and the courses' background.
pub fn heatmap(table: &Table, cfg: &EvalConfig) -> RgbImage {
    let lay = heatmap_layout(table, cfg);
    let mut img = RgbImage::from_pixel(lay.width, lay.height, image::Rgb([255, 255, 255]));
    for &(x, y, w, c) in &lay.cells {
        fill_rect(&mut img, x, y, w as i64, CELL_H as i64, c);
        frame(&mut img, x, y, w as i64, CELL_H as i64, 1, WHITE);
    }
    let (bx, by) = lay.legend_bar;
    for k in 0..LEGEND_BAR as i64 {
        let c = rate_colour(k as f64 / (LEGEND_BAR - 1) as f64);
        fill_rect(&mut img, bx + k, by, 1, 7 * SCALE as i64, c);
    }
    for l in &lay.labels {
        draw_text(&mut img, l.x, l.y, &l.text, SCALE, INK);
    }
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::courses::{grid, CourseSpec};
    use crate::preview::draw::has_glyph;

    /// A table of every default course and `policies`, `trials` per cell, success rates
    /// cycling through 0, 1/3, 2/3 and 1, on `background`.
    fn table(policies: &[&str], trials: usize, background: Background, seed: u64) -> Table {
        let cfg = EvalConfig::default();
        let courses: Vec<CourseSpec> = grid(&cfg.courses)
            .into_iter()
            .map(|s| CourseSpec {
                background,
                seed,
                ..s
            })
            .collect();
        let mut cells = Vec::new();
        for c in 0..courses.len() {
            for p in 0..policies.len() {
                let rate = ((c + p) % 4) as f64 / 3.0;
                cells.push(Cell {
                    course: c,
                    policy: p,
                    successes: 0,
                    success_rate: rate,
                    mean_success_time: None,
                    mean_progress: rate,
                    falls: 0,
                    trunk_contacts: 0,
                    episodes: Vec::new(),
                });
            }
        }
        Table {
            policies: policies.iter().map(|p| p.to_string()).collect(),
            courses,
            trials,
            seed: 1,
            cells,
        }
    }

    #[test]
    fn heatmap_texts_fit_and_every_glyph_is_drawn() {
        let cfg = EvalConfig::default();
        for (policies, trials, background) in [
            (&["builtin:teacher"][..], 1, Background::Flat),
            (
                &[
                    "builtin:high",
                    "builtin:low",
                    "models/a_long_student_name.onnx",
                ][..],
                10,
                Background::Rough,
            ),
        ] {
            let t = table(policies, trials, background, 7);
            let lay = heatmap_layout(&t, &cfg);
            let img = heatmap(&t, &cfg);
            assert_eq!(img.dimensions(), (lay.width, lay.height));
            for l in &lay.labels {
                // inside the picture, descenders included
                assert!(l.x >= 0 && l.y >= 0, "{l:?}");
                let right = l.x as u32 + text_width(&l.text, SCALE);
                let bottom = l.y as u32 + 9 * SCALE;
                assert!(right <= lay.width && bottom <= lay.height, "{l:?} clipped");
                for c in l.text.chars() {
                    assert!(has_glyph(c), "{c:?} in {l:?}");
                }
            }
            let texts: Vec<&str> = lay.labels.iter().map(|l| l.text.as_str()).collect();
            // wrapped lines joined back
            let all = texts.join(" ");
            // the full names: builtin ones with their prefix, files by their stem
            for p in policies {
                let want = policy_label(p);
                assert!(texts.contains(&want.as_str()), "{want}: {texts:?}");
            }
            // trials counted right, the combined panel names the obstacle top
            let count = if trials == 1 {
                "1 trial per cell"
            } else {
                "10 trials per cell"
            };
            assert!(all.contains(count), "{all}");
            assert!(!all.contains("1 trials"), "{all}");
            assert!(all.contains("above the top of the 0.25 m"), "{all}");
            let ground = match background {
                Background::Flat => "background: flat",
                Background::Rough => "background: rough (seed 7)",
            };
            assert!(texts.contains(&ground), "{texts:?}");
            // the markdown says the same
            let md = markdown(&t, &cfg);
            assert!(md.contains(count), "{md}");
            let md_ground = ground.replace("background:", "Background:");
            assert!(md.contains(&md_ground), "{md}");
        }
    }

    #[test]
    fn policy_labels_keep_names_apart() {
        assert_eq!(policy_label("builtin:high"), "builtin:high");
        assert_eq!(policy_label("models/student.onnx"), "student");
        assert_eq!(policy_label("high.onnx"), "high");
        assert_ne!(policy_label("builtin:high"), policy_label("high.onnx"));
        assert_eq!(count(1, "trial", "trials"), "1 trial");
        assert_eq!(count(0, "trial", "trials"), "0 trials");
        assert_eq!(
            wrap("clearance (m) above the ground", 2, 130),
            ["clearance", "(m) above", "the ground"]
        );
    }
}
