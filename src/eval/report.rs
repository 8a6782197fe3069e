//! The evaluation's files: `results.md` (one table per course kind: rows are the swept
//! value, columns the policies, cells the success rate with its 95 % interval; then how the
//! failures happened and which commands each policy used), `results.csv` (one line per
//! cell), `results.json` (config, per policy the outcome totals, per course kind and policy
//! the commands used, every cell and every episode) and `heatmap.png` (the paper's figure:
//! one panel per course kind, success rate coloured from red to green, labelled `85 ±9`).
//!
//! Course kinds are grouped in order of first appearance in the table; a row is labelled by
//! [`row_label`].

use std::path::Path;

use image::RgbImage;
use serde::Serialize;

use super::episode::{CommandMeans, Outcome};
use super::table::{Cell, EvalConfig, OutcomeCounts, Table};
use crate::atomic::Staging;
use crate::courses::{value_text, Background, CourseKind, CourseSpec};
use crate::preview::draw::{
    count, draw_text, fill_rect, frame, has_glyph, line_height, ramp, text_width, wrap, write_png,
    Colour, INK,
};
use crate::Result;

/// The files [`write()`] creates, in order.
pub const FILES: [&str; 4] = ["results.md", "results.csv", "results.json", "heatmap.png"];

/// What a course kind's value means, for table headings.
pub fn value_meaning(kind: CourseKind, cfg: &EvalConfig) -> String {
    kind.value_meaning(&cfg.courses)
}

/// A course's row label: its swept value (`0.45`), or for the kinds with a second
/// parameter both (`pitch 0.20 · 0.45`; see [`CourseSpec::label`]).
pub fn row_label(spec: &CourseSpec) -> String {
    spec.label()
}

/// A kind's title (`Overhanging`, `Tilted ceiling (pitch)`).
fn kind_title(kind: CourseKind) -> &'static str {
    kind.title()
}

/// A rate in whole percent.
fn pct(x: f64) -> String {
    format!("{:.0}", x * 100.0)
}

/// A Markdown cell: the success rate and its 95 % interval, percent (`85 [64–95]`).
fn md_cell(cell: &Cell) -> String {
    format!(
        "{} [{}–{}]",
        pct(cell.success_rate),
        pct(cell.ci_low),
        pct(cell.ci_high)
    )
}

/// A heatmap cell: the success rate and half the interval's width, percent (`85 ±9`).
fn heatmap_cell(cell: &Cell) -> String {
    format!("{} ±{}", pct(cell.success_rate), pct(cell.ci_half_width()))
}

/// Per policy: the outcomes of all its episodes and, where the courses' feasibility is known,
/// the feasible cells it did not always pass.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PolicySummary {
    /// The policy's name.
    pub policy: String,
    /// Its episodes by outcome, over every course.
    pub outcomes: OutcomeCounts,
    /// Cells whose course is feasible (`None` if no course's feasibility is known).
    pub feasible_cells: Option<usize>,
    /// Feasible cells with at least one failed episode.
    pub feasible_but_failed: Option<usize>,
    /// Failed episodes on feasible courses.
    pub feasible_but_failed_episodes: Option<usize>,
}

/// The summaries of every policy, in column order.
pub fn policy_summaries(table: &Table) -> Vec<PolicySummary> {
    (0..table.policies.len())
        .map(|p| {
            let cells: Vec<&Cell> = (0..table.courses.len()).map(|c| table.cell(c, p)).collect();
            let mut outcomes = OutcomeCounts::default();
            for c in &cells {
                outcomes.success += c.outcomes.success;
                outcomes.fell += c.outcomes.fell;
                outcomes.blocked_by_step += c.outcomes.blocked_by_step;
                outcomes.blocked_by_ceiling += c.outcomes.blocked_by_ceiling;
                outcomes.timeout += c.outcomes.timeout;
            }
            let known = cells.iter().any(|c| c.feasible.is_some());
            let feasible: Vec<&&Cell> = cells.iter().filter(|c| c.feasible == Some(true)).collect();
            PolicySummary {
                policy: table.policies[p].clone(),
                outcomes,
                feasible_cells: known.then_some(feasible.len()),
                feasible_but_failed: known.then(|| {
                    feasible
                        .iter()
                        .filter(|c| c.outcomes.failures() > 0)
                        .count()
                }),
                feasible_but_failed_episodes: known
                    .then(|| feasible.iter().map(|c| c.outcomes.failures()).sum()),
            }
        })
        .collect()
}

/// The commands one policy used on one course kind ("the commands used per grid").
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct KindCommands {
    /// The course kind.
    pub kind: CourseKind,
    /// The policy's name.
    pub policy: String,
    /// Its episodes on the kind's courses.
    pub episodes: usize,
    /// Mean over those episodes of each episode's mean command.
    pub commands: CommandMeans,
}

/// [`KindCommands`] of every course kind (in order of first appearance) and policy.
pub fn commands_by_kind(table: &Table) -> Vec<KindCommands> {
    table
        .kinds()
        .into_iter()
        .flat_map(|kind| {
            (0..table.policies.len()).map(move |p| KindCommands {
                kind,
                policy: table.policies[p].clone(),
                episodes: table.courses_of(kind).len() * table.trials,
                commands: table.commands_of(kind, p),
            })
        })
        .collect()
}

/// The Markdown report.
pub fn markdown(table: &Table, cfg: &EvalConfig) -> String {
    let e = &cfg.episode;
    let mut s = String::from("# Success rates\n\n");
    s += &format!(
        "{} per cell, seed {}; success = trunk centre within {} m of the goal {} m away \
         within {} s, without falling. Policy rate {} Hz. Background: {}. Per trial: start \
         offset ±{} m, start yaw ±{} rad, lags ×(1 ± {}), speed limit ×(1 ± {}), own sensor \
         noise{}. Cells: success rate, percent [95 % Wilson interval].\n",
        count(table.trials, "trial", "trials"),
        table.seed,
        e.goal_radius,
        cfg.courses.distance,
        e.time_limit,
        e.policy_rate,
        backgrounds(table),
        e.start_jitter,
        e.start_yaw,
        e.lag_jitter,
        e.speed_jitter,
        if table
            .courses
            .iter()
            .any(|c| c.background == Background::Rough)
        {
            ", own rough ground"
        } else {
            ""
        }
    );
    if e.stuck_time > 0.0 {
        s += &format!(
            "An episode stuck at a step or a ceiling for {} s ends there, as that block \
             (`stuck` in results.json).\n",
            e.stuck_time
        );
    }
    for kind in table.kinds() {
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
        let courses = table.courses_of(kind);
        for &c in &courses {
            s += &format!("| {} |", row_label(&table.courses[c]));
            for p in 0..table.policies.len() {
                s += &format!(" {} |", md_cell(table.cell(c, p)));
            }
            s += "\n";
        }
        s += "\nEpisodes by outcome, mean time to the goal of the successes, and the mean \
              commands (absolute vx m/s, vy m/s, yaw rate rad/s, roll rad, pitch rad; body \
              height m):\n\n";
        s += "| policy | success | fell | blocked by step | blocked by ceiling | timeout | \
              time, s | vx | vy | yaw rate | roll | pitch | height |\n";
        s += "| --- |";
        s += &" ---: |".repeat(12);
        s += "\n";
        for (p, name) in table.policies.iter().enumerate() {
            let cells: Vec<&Cell> = courses.iter().map(|&c| table.cell(c, p)).collect();
            let n = |o: Outcome| cells.iter().map(|c| c.outcomes.get(o)).sum::<usize>();
            let ok: Vec<f64> = cells
                .iter()
                .flat_map(|c| &c.episodes)
                .filter(|e| e.outcome == Outcome::Success)
                .map(|e| e.time as f64)
                .collect();
            let time = super::stats::mean(ok).map_or("-".to_string(), |t| format!("{t:.1}"));
            let m = table.commands_of(kind, p).to_array();
            s += &format!(
                "| {name} | {} | {} | {} | {} | {} | {time} | {:.2} | {:.2} | {:.2} | {:.3} | \
                 {:.3} | {:.3} |\n",
                n(Outcome::Success),
                n(Outcome::Fell),
                n(Outcome::BlockedByStep),
                n(Outcome::BlockedByCeiling),
                n(Outcome::Timeout),
                m[0],
                m[1],
                m[2],
                m[3],
                m[4],
                m[5]
            );
        }
    }
    let summaries = policy_summaries(table);
    if summaries.iter().any(|p| p.feasible_cells.is_some()) {
        s += "\n## Feasible but failed\n\n";
        for p in summaries {
            if let (Some(f), Some(cells), Some(eps)) = (
                p.feasible_cells,
                p.feasible_but_failed,
                p.feasible_but_failed_episodes,
            ) {
                s += &format!(
                    "- {}: {cells} of {f} feasible cells failed at least once ({})\n",
                    p.policy,
                    count(eps, "episode", "episodes")
                );
            }
        }
    }
    s
}

/// The CSV report: a header and one line per cell.
pub fn csv(table: &Table) -> String {
    let mut s = String::from(
        "kind,value,second,background,course,policy,trials,successes,success_rate,mean_success_time,\
         mean_progress,falls,trunk_contacts,ci_low,ci_high,blocked_by_step,blocked_by_ceiling,\
         timeouts,feasible,cmd_vx,cmd_vy,cmd_yaw_rate,cmd_roll,cmd_pitch,cmd_height\n",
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
        let m = cell.commands.to_array();
        s += &format!(
            "{},{},{},{},{},{},{},{},{},{},{:.4},{},{},{:.4},{:.4},{},{},{},{},{:.4},{:.4},{:.4},\
             {:.4},{:.4},{:.4}\n",
            c.kind,
            value_text(c.value),
            c.second.map_or(String::new(), value_text),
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
            cell.trunk_contacts,
            cell.ci_low,
            cell.ci_high,
            cell.outcomes.blocked_by_step,
            cell.outcomes.blocked_by_ceiling,
            cell.outcomes.timeout,
            cell.feasible.map_or(String::new(), |f| f.to_string()),
            m[0],
            m[1],
            m[2],
            m[3],
            m[4],
            m[5]
        );
    }
    s
}

#[derive(Serialize)]
struct JsonReport<'a> {
    schema: &'static str,
    version: &'static str,
    config: &'a EvalConfig,
    policy_summary: Vec<PolicySummary>,
    commands_by_kind: Vec<KindCommands>,
    #[serde(flatten)]
    table: &'a Table,
}

/// The JSON report: the config, per policy its outcome totals (and feasible-but-failed
/// counts when known), per course kind and policy the commands used, every cell and every
/// episode.
pub fn json(table: &Table, cfg: &EvalConfig) -> String {
    let report = JsonReport {
        schema: "terraingen.eval/2",
        version: env!("CARGO_PKG_VERSION"),
        config: cfg,
        policy_summary: policy_summaries(table),
        commands_by_kind: commands_by_kind(table),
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

/// `text` with every character the heatmap's font lacks replaced by `?`.
fn drawable(text: &str) -> String {
    text.chars()
        .map(|c| if has_glyph(c) { c } else { '?' })
        .collect()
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

/// The column headings of `policies`: [`policy_label`], or the full name given where two
/// policies would get the same label (`a/student.onnx` and `b/student.onnx`), drawable.
fn policy_labels(policies: &[String]) -> Vec<String> {
    let short: Vec<String> = policies.iter().map(|p| policy_label(p)).collect();
    short
        .iter()
        .zip(policies)
        .map(|(s, full)| {
            let clash = short.iter().filter(|o| *o == s).count() > 1;
            drawable(if clash { full } else { s })
        })
        .collect()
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
/// columns (all as wide as the longest policy name or cell text needs) or [`MIN_PANEL_W`];
/// the footer lines set the width if they are wider, and the height holds the last line.
/// Nothing is drawn outside the image.
fn heatmap_layout(table: &Table, cfg: &EvalConfig) -> Heatmap {
    let kinds = table.kinds();
    let names = policy_labels(&table.policies);
    // every column as wide as the longest name or cell text, so cells compare by area
    let w = names
        .iter()
        .map(|n| text_width(n, SCALE) + 12)
        .chain(
            table
                .cells
                .iter()
                .map(|c| text_width(&heatmap_cell(c), SCALE) + 12),
        )
        .fold(CELL_W, u32::max);
    let col_w = vec![w; names.len()];
    let label_w = table
        .courses
        .iter()
        .map(|c| text_width(&drawable(&row_label(c)), SCALE) + 10)
        .fold(text_width("0.000", SCALE) + 10, u32::max);
    let cells_w = label_w + col_w.iter().sum::<u32>();
    let panel_w = cells_w.max(MIN_PANEL_W);
    let heads: Vec<Vec<String>> = kinds
        .iter()
        .map(|&k| {
            let mut lines = vec![drawable(kind_title(k))];
            lines.extend(
                wrap(&row_meaning(k, cfg), SCALE, panel_w)
                    .iter()
                    .map(|l| drawable(l)),
            );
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
                text: drawable(&row_label(&table.courses[c])),
            });
            for (p, (&x, &w)) in col_x.iter().zip(&col_w).enumerate() {
                let cell = table.cell(c, p);
                cells.push((x, cy, w, rate_colour(cell.success_rate)));
                let t = heatmap_cell(cell);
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
        "cell: success rate ± half the 95 % Wilson interval".to_string(),
        format!(
            "{} per cell, goal {} m away within {} s",
            count(table.trials, "trial", "trials"),
            cfg.courses.distance,
            cfg.episode.time_limit
        ),
        drawable(&format!("background: {}", backgrounds(table))),
    ];
    let n_notes = notes.len() as u32;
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
    let legend_w = (bx.max(0) as u32) + LEGEND_BAR;
    let width = panels_w.max(text_w + PAD).max(legend_w + PAD).max(200);
    let height = ly as u32 + n_notes * LINE + line_height(SCALE) + PAD;
    Heatmap {
        width,
        height,
        cells,
        legend_bar: (bx, ly),
        labels,
    }
}

/// The heatmap: one panel per course kind side by side, rows = value (largest on top),
/// columns = policies (full names), each cell coloured by its success rate and labelled
/// `rate ±half-interval` in percent (`85 ±9`); below, the colour scale, what a cell says, the trials
/// per cell and the courses' background.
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
    use crate::courses::grid;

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
                let successes = ((c + p) % 4) * trials / 3;
                let rate = successes as f64 / trials as f64;
                let (ci_low, ci_high) = crate::eval::stats::wilson(successes, trials, 1.96);
                cells.push(Cell {
                    course: c,
                    policy: p,
                    successes,
                    success_rate: rate,
                    ci_low,
                    ci_high,
                    mean_success_time: None,
                    mean_progress: rate,
                    falls: 0,
                    outcomes: OutcomeCounts {
                        success: successes,
                        timeout: trials - successes,
                        ..OutcomeCounts::default()
                    },
                    trunk_contacts: 0,
                    commands: CommandMeans::default(),
                    feasible: None,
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
        let many: Vec<String> = (0..9).map(|k| format!("runs/policy_{k}.onnx")).collect();
        let many: Vec<&str> = many.iter().map(String::as_str).collect();
        for (policies, trials, background, courses) in [
            (&["builtin:teacher"][..], 1, Background::Flat, usize::MAX),
            (
                &[
                    "builtin:high",
                    "builtin:low",
                    "models/a_long_student_name.onnx",
                ][..],
                10,
                Background::Rough,
                usize::MAX,
            ),
            // one course, one policy: the footer sets the width
            (&["builtin:low"][..], 20, Background::Flat, 1),
            // many policies on a few courses of one kind
            (&many[..], 20, Background::Rough, 3),
        ] {
            let mut t = table(policies, trials, background, 7);
            if courses < t.courses.len() {
                t.courses.truncate(courses);
                t.cells.truncate(courses * policies.len());
            }
            let lay = heatmap_layout(&t, &cfg);
            let img = heatmap(&t, &cfg);
            assert_eq!(img.dimensions(), (lay.width, lay.height));
            // the cells and the legend's colour bar inside the picture too
            for &(x, y, w, _) in &lay.cells {
                assert!(x >= 0 && y >= 0);
                assert!(x as u32 + w <= lay.width && y as u32 + CELL_H <= lay.height);
            }
            let (bx, by) = lay.legend_bar;
            assert!(bx as u32 + LEGEND_BAR <= lay.width && by as u32 + 7 * SCALE <= lay.height);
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
                "1 trial per cell".to_string()
            } else {
                format!("{trials} trials per cell")
            };
            let count = count.as_str();
            assert!(all.contains(count), "{all}");
            assert!(!all.contains("1 trials"), "{all}");
            if courses == usize::MAX {
                assert!(all.contains("above the top of the 0.25 m"), "{all}");
            }
            // every cell says its rate and interval
            for cell in &t.cells {
                let want = format!(
                    "{:.0} ±{:.0}",
                    cell.success_rate * 100.0,
                    (cell.ci_high - cell.ci_low) * 50.0
                );
                assert!(texts.contains(&want.as_str()), "{want}");
            }
            assert!(all.contains("95 % Wilson interval"), "{all}");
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
    fn kinds_are_grouped_in_order_of_first_appearance() {
        let cfg = EvalConfig::default();
        let mut t = table(&["builtin:high"], 4, Background::Flat, 0);
        // obstacles first, then the overhanging courses
        let (over, rest): (Vec<usize>, Vec<usize>) =
            (0..t.courses.len()).partition(|&c| t.courses[c].kind == CourseKind::Overhanging);
        let order: Vec<usize> = rest.into_iter().chain(over).collect();
        t.courses = order.iter().map(|&c| t.courses[c]).collect();
        t.cells = order
            .iter()
            .enumerate()
            .map(|(i, &c)| Cell {
                course: i,
                ..t.cells[c].clone()
            })
            .collect();
        assert_eq!(
            t.kinds(),
            [
                CourseKind::Obstacle,
                CourseKind::Combined,
                CourseKind::Overhanging
            ]
        );
        let md = markdown(&t, &cfg);
        let at = |h: &str| md.find(h).unwrap_or_else(|| panic!("{h}"));
        assert!(at("## Obstacle") < at("## Combined") && at("## Combined") < at("## Overhanging"));
        // cells with their intervals: 4 trials, 1 success: 25 [5–70]
        assert!(md.contains("| 25 [5–70] |"), "{md}");
        assert_eq!(kind_title(CourseKind::Overhanging), "Overhanging");
        assert_eq!(row_label(&t.courses[0]), "0.05");
    }

    #[test]
    fn policy_labels_keep_names_apart() {
        assert_eq!(
            policy_labels(&[
                "a/student.onnx".into(),
                "b/student.onnx".into(),
                "builtin:high".into(),
                "c/other.onnx".into()
            ]),
            ["a/student.onnx", "b/student.onnx", "builtin:high", "other"]
        );
        assert_eq!(drawable("pölicy"), "p?licy");
        assert_eq!(drawable("85 ±9 · w 0.50 – 3×"), "85 ±9 · w 0.50 – 3×");
        // the heatmap's glyphs beyond ASCII are drawn as their own shapes, not as `?`
        let ink = |text: &str| {
            let mut img = RgbImage::from_pixel(40, 30, image::Rgb([255, 255, 255]));
            draw_text(&mut img, 2, 2, text, 2, INK);
            img.pixels()
                .enumerate()
                .filter(|(_, p)| p.0 != [255, 255, 255])
                .map(|(k, _)| k)
                .collect::<Vec<_>>()
        };
        let unknown = ink("?");
        for c in ['±', '·', '–', '×'] {
            let px = ink(&c.to_string());
            assert!(!px.is_empty() && px != unknown, "{c:?}");
        }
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

    #[test]
    fn feasible_but_failed_is_counted_once_feasibility_is_known() {
        let cfg = EvalConfig::default();
        let mut t = table(&["builtin:high", "builtin:low"], 3, Background::Flat, 0);
        // unknown: null counts, no section
        assert!(policy_summaries(&t)
            .iter()
            .all(|p| p.feasible_but_failed.is_none()));
        assert!(!markdown(&t, &cfg).contains("Feasible but failed"));
        // courses 0 and 1 feasible, 2 not, the rest unknown
        for cell in &mut t.cells {
            cell.feasible = match cell.course {
                0 | 1 => Some(true),
                2 => Some(false),
                _ => None,
            };
        }
        let s = policy_summaries(&t);
        for (p, summary) in s.iter().enumerate() {
            let failed: Vec<usize> = [0, 1]
                .into_iter()
                .map(|c| t.cell(c, p).outcomes.failures())
                .collect();
            assert_eq!(summary.feasible_cells, Some(2));
            assert_eq!(
                summary.feasible_but_failed,
                Some(failed.iter().filter(|&&f| f > 0).count())
            );
            assert_eq!(
                summary.feasible_but_failed_episodes,
                Some(failed.iter().sum())
            );
        }
        // the helper's rates cycle, so High passes 0 of 3 on course 0 and 1 of 3 on course
        // 1: both feasible cells failed, with 3 + 2 failed episodes
        assert_eq!(s[0].feasible_but_failed, Some(2));
        assert_eq!(s[0].feasible_but_failed_episodes, Some(5));
        let md = markdown(&t, &cfg);
        assert!(md.contains("## Feasible but failed"), "{md}");
        assert!(
            md.contains(&format!(
                "- builtin:high: 2 of 2 feasible cells failed at least once ({} episodes)",
                s[0].feasible_but_failed_episodes.unwrap()
            )),
            "{md}"
        );
        let json: serde_json::Value = serde_json::from_str(&json(&t, &cfg)).unwrap();
        assert_eq!(json["policy_summary"][0]["feasible_cells"], 2);
        // cells are course-major: course 2's first cell is cell 4
        assert_eq!(json["cells"][4]["feasible"], false);
        assert_eq!(json["cells"][2]["feasible"], true);
        assert!(json["cells"][6]["feasible"].is_null());
    }
}
