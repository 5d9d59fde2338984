//! The distance of every cylinder over time as an SVG plot: one line per cylinder, the warning
//! and stop thresholds as dashed lines, the spans that violate them shaded.

use std::fmt::Write as _;

use crate::config::Level;

use super::report::Report;

const WIDTH: f64 = 960.0;
const HEIGHT: f64 = 540.0;
const LEFT: f64 = 70.0;
const RIGHT: f64 = 200.0;
const TOP: f64 = 40.0;
const BOTTOM: f64 = 50.0;
/// Longer series are reduced to the smallest and largest value of each bucket: the minima a
/// safety engineer looks for are kept.
const MAX_POINTS: usize = 4000;
/// The colour of a level's lines and shading.
fn level_colour(level: Level) -> &'static str {
    match level {
        Level::Warning => "#ff9900",
        Level::Stop => "#d62728",
    }
}

const COLOURS: [&str; 10] = [
    "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f",
    "#bcbd22", "#17becf",
];

/// 1, 2 or 5 times a power of ten, so that about `count` steps span `range`.
fn tick_step(range: f64, count: f64) -> f64 {
    let raw = (range / count).max(f64::MIN_POSITIVE);
    let power = 10f64.powf(raw.log10().floor());
    [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .map(|m| m * power)
        .find(|step| *step >= raw)
        .unwrap_or(10.0 * power)
}

fn escape(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// The sample indices to draw for one series: all of them, or each bucket's minimum and maximum.
fn reduced(values: &[f64]) -> Vec<usize> {
    if values.len() <= MAX_POINTS {
        return (0..values.len()).collect();
    }
    let bucket = values.len().div_ceil(MAX_POINTS / 2);
    let mut kept = Vec::with_capacity(MAX_POINTS);
    for start in (0..values.len()).step_by(bucket) {
        let end = (start + bucket).min(values.len());
        let key = |i: &usize| {
            let v = values[*i];
            if v.is_nan() {
                f64::INFINITY
            } else {
                v
            }
        };
        let lowest = (start..end).min_by(|a, b| key(a).total_cmp(&key(b)));
        let highest = (start..end).max_by(|a, b| values[*a].total_cmp(&values[*b]));
        let mut pair: Vec<usize> = lowest.into_iter().chain(highest).collect();
        pair.sort_unstable();
        pair.dedup();
        kept.extend(pair);
    }
    kept
}

/// The plot of `report` as an SVG document; `title` names the recording.
pub fn svg_plot(report: &Report, title: &str) -> String {
    let t0 = report.first_ns.unwrap_or(0);
    let duration = report.last_ns.map_or(0.0, |t| (t - t0) as f64 * 1e-9);
    let x_max = if duration > 0.0 { duration } else { 1.0 };
    let y_max = if report.max_distance > 0.0 {
        report.max_distance
    } else {
        1.0
    };
    let plot_w = WIDTH - LEFT - RIGHT;
    let plot_h = HEIGHT - TOP - BOTTOM;
    let x = |seconds: f64| LEFT + seconds / x_max * plot_w;
    // Beyond the margin is drawn on the top edge: the distance is known to be at least that.
    let y = |metres: f64| TOP + plot_h - metres.min(y_max) / y_max * plot_h;
    let mut svg = String::new();
    let _ = writeln!(
        svg,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{WIDTH}" height="{HEIGHT}" viewBox="0 0 {WIDTH} {HEIGHT}" font-family="sans-serif" font-size="12">"#
    );
    let _ = writeln!(
        svg,
        r#"<rect x="0" y="0" width="{WIDTH}" height="{HEIGHT}" fill="white"/>"#
    );
    let _ = writeln!(
        svg,
        r#"<text x="{}" y="24" font-size="15" text-anchor="middle">{}</text>"#,
        LEFT + plot_w / 2.0,
        escape(title)
    );
    // Violation spans behind everything else.
    for cylinder in &report.cylinders {
        for v in &cylinder.violations {
            let colour = level_colour(v.level);
            let opacity = match v.level {
                Level::Warning => 0.12,
                Level::Stop => 0.18,
            };
            let x0 = x((v.start_ns - t0) as f64 * 1e-9);
            let x1 = x((v.end_ns - t0) as f64 * 1e-9).max(x0 + 1.0);
            let _ = writeln!(
                svg,
                r#"<rect class="violation" data-level="{}" data-cylinder="{}" x="{x0:.2}" y="{TOP}" width="{:.2}" height="{plot_h}" fill="{colour}" fill-opacity="{opacity}"/>"#,
                v.level.name(),
                escape(&cylinder.name),
                x1 - x0
            );
        }
    }
    // Axes and ticks.
    let _ = writeln!(
        svg,
        r##"<rect x="{LEFT}" y="{TOP}" width="{plot_w}" height="{plot_h}" fill="none" stroke="#333"/>"##
    );
    let x_step = tick_step(x_max, 8.0);
    let mut tick = 0.0;
    while tick <= x_max * (1.0 + 1e-9) {
        let _ = writeln!(
            svg,
            r##"<line x1="{0:.2}" y1="{1}" x2="{0:.2}" y2="{2}" stroke="#333"/><text x="{0:.2}" y="{3}" text-anchor="middle">{4}</text>"##,
            x(tick),
            TOP + plot_h,
            TOP + plot_h + 5.0,
            TOP + plot_h + 18.0,
            format_tick(tick, x_step)
        );
        tick += x_step;
    }
    let y_step = tick_step(y_max, 6.0);
    let mut tick = 0.0;
    while tick <= y_max * (1.0 + 1e-9) {
        let _ = writeln!(
            svg,
            r##"<line x1="{0}" y1="{1:.2}" x2="{2}" y2="{1:.2}" stroke="#333"/><line x1="{2}" y1="{1:.2}" x2="{3}" y2="{1:.2}" stroke="#ddd"/><text x="{4}" y="{5:.2}" text-anchor="end">{6}</text>"##,
            LEFT - 5.0,
            y(tick),
            LEFT,
            LEFT + plot_w,
            LEFT - 8.0,
            y(tick) + 4.0,
            format_tick(tick, y_step)
        );
        tick += y_step;
    }
    let _ = writeln!(
        svg,
        r#"<text x="{}" y="{}" text-anchor="middle">time since the first sample (s)</text>"#,
        LEFT + plot_w / 2.0,
        HEIGHT - 12.0
    );
    let _ = writeln!(
        svg,
        r#"<text transform="translate(18 {}) rotate(-90)" text-anchor="middle">distance (m); the top edge: beyond the margin {} m</text>"#,
        TOP + plot_h / 2.0,
        report.max_distance
    );
    // Thresholds: one dashed line per distinct value and level.
    let mut lines: Vec<(Level, f64, Vec<&str>)> = Vec::new();
    for c in &report.cylinders {
        let Some(thresholds) = c.thresholds else {
            continue;
        };
        for level in Level::ALL {
            let value = thresholds.distance(level);
            match lines
                .iter_mut()
                .find(|(l, v, _)| *l == level && *v == value)
            {
                Some((_, _, names)) => names.push(&c.name),
                None => lines.push((level, value, vec![&c.name])),
            }
        }
    }
    for (level, value, names) in &lines {
        let colour = level_colour(*level);
        let whose = if names.len() == report.cylinders.len() {
            String::new()
        } else {
            format!(" ({})", names.join(", "))
        };
        let _ = writeln!(
            svg,
            r#"<line class="threshold" data-level="{}" data-value="{value}" x1="{LEFT}" y1="{1:.2}" x2="{2}" y2="{1:.2}" stroke="{colour}" stroke-dasharray="6 4" stroke-width="1.5"/><text x="{3}" y="{4:.2}" fill="{colour}">{5} {value} m{6}</text>"#,
            level.name(),
            y(*value),
            LEFT + plot_w,
            LEFT + 4.0,
            y(*value) - 4.0,
            level.name(),
            escape(&whose)
        );
    }
    // One line per cylinder, broken where there is no distance.
    for (i, cylinder) in report.cylinders.iter().enumerate() {
        let colour = COLOURS[i % COLOURS.len()];
        let values: Vec<f64> = report.series.iter().map(|(_, d)| d[i]).collect();
        let mut runs: Vec<String> = Vec::new();
        let mut run = String::new();
        for k in reduced(&values) {
            let value = values[k];
            if value.is_nan() {
                if !run.is_empty() {
                    runs.push(std::mem::take(&mut run));
                }
                continue;
            }
            let seconds = (report.series[k].0 - t0) as f64 * 1e-9;
            let _ = write!(run, "{:.2},{:.2} ", x(seconds), y(value));
        }
        if !run.is_empty() {
            runs.push(run);
        }
        for points in runs {
            let _ = writeln!(
                svg,
                r#"<polyline class="distance" data-cylinder="{}" points="{}" fill="none" stroke="{colour}" stroke-width="1.5"/>"#,
                escape(&cylinder.name),
                points.trim_end()
            );
        }
        let legend_y = TOP + 10.0 + 18.0 * i as f64;
        let minimum = cylinder
            .min
            .as_ref()
            .map_or("-".to_string(), |(_, m)| format!("{:.3} m", m.distance));
        let _ = writeln!(
            svg,
            r#"<line x1="{0}" y1="{1:.2}" x2="{2}" y2="{1:.2}" stroke="{colour}" stroke-width="3"/><text x="{3}" y="{4:.2}">{5} (min {6})</text>"#,
            LEFT + plot_w + 12.0,
            legend_y,
            LEFT + plot_w + 32.0,
            LEFT + plot_w + 38.0,
            legend_y + 4.0,
            escape(&cylinder.name),
            minimum
        );
    }
    svg.push_str("</svg>\n");
    svg
}

/// A tick label with as many decimals as the step needs.
fn format_tick(value: f64, step: f64) -> String {
    let decimals = (-step.log10().floor()).max(0.0) as usize;
    format!("{value:.decimals$}")
}
