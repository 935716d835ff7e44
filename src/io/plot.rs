//! `[[output.plot]]`: PNG line plots of `series.csv` columns (plotters), drawn when a run ends — completed,
//! interrupted or failed — from the rows written. Counterpart of `cli::tradeoff::plot` (its log-log plot).
use super::output::{OutputError, Series};
use crate::scene::Scene;
use std::path::Path;

/// Draw every plot the scene asks for into `dir`.
pub fn write_plots(dir: &Path, scene: &Scene, series: &Series) -> Result<(), OutputError> {
    for plot in &scene.output.plots {
        let mut names = vec!["time", plot.x.as_str()];
        names.extend(plot.y.iter().map(|y| y.as_str()));
        let all = series.columns(&names);
        // The rows from `from` on.
        let keep: Vec<bool> = all[0].iter().map(|&t| t >= plot.from).collect();
        let columns: Vec<Vec<f64>> = all[1..]
            .iter()
            .map(|c| {
                c.iter()
                    .zip(&keep)
                    .filter(|(_, k)| **k)
                    .map(|(v, _)| *v)
                    .collect()
            })
            .collect();
        let path = dir.join(&plot.file);
        draw(&path, &plot.x, &plot.y, &columns).map_err(|message| OutputError::Write {
            path: path.clone(),
            source: std::io::Error::other(message),
        })?;
    }
    Ok(())
}

fn draw(path: &Path, x: &str, ys: &[String], columns: &[Vec<f64>]) -> Result<(), String> {
    use plotters::prelude::*;
    let text = register_font();
    let finite = |a: f64, b: f64| a.is_finite() && b.is_finite();
    let lines: Vec<Vec<(f64, f64)>> = columns[1..]
        .iter()
        .map(|c| {
            columns[0]
                .iter()
                .zip(c)
                .filter(|(a, b)| finite(**a, **b))
                .map(|(a, b)| (*a, *b))
                .collect()
        })
        .collect();
    let all = lines.iter().flatten();
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for &(a, b) in all {
        (x0, x1, y0, y1) = (x0.min(a), x1.max(a), y0.min(b), y1.max(b));
    }
    if !x0.is_finite() {
        // Nothing finite to draw yet (say, a run that stopped at once): an empty frame.
        (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
    }
    let pad = |a: f64, b: f64| {
        if b > a {
            0.05 * (b - a)
        } else {
            a.abs().max(1.0) * 0.05
        }
    };
    let (px, py) = (pad(x0, x1), pad(y0, y1));
    let root = BitMapBackend::new(path, (900, 600)).into_drawing_area();
    let e = |e: &dyn std::fmt::Display| e.to_string();
    root.fill(&WHITE).map_err(|x| e(&x))?;
    let mut builder = ChartBuilder::on(&root);
    builder.margin(20);
    if text {
        builder
            .caption(format!("{} against {x}", ys.join(", ")), ("sans-serif", 20))
            .x_label_area_size(45)
            .y_label_area_size(80);
    }
    let mut chart = builder
        .build_cartesian_2d(x0 - px..x1 + px, y0 - py..y1 + py)
        .map_err(|x| e(&x))?;
    if text {
        chart
            .configure_mesh()
            .x_desc(x)
            .y_label_formatter(&|v| format!("{v:.3e}"))
            .draw()
            .map_err(|x| e(&x))?;
    }
    let colours = [BLUE, RED, GREEN, MAGENTA, BLACK, CYAN];
    for (k, (line, name)) in lines.iter().zip(ys).enumerate() {
        let colour = colours[k % colours.len()];
        let drawn = chart
            .draw_series(LineSeries::new(line.iter().copied(), colour))
            .map_err(|x| e(&x))?;
        if text {
            drawn
                .label(name.as_str())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour));
        }
    }
    if text {
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|x| e(&x))?;
    }
    root.present().map_err(|x| e(&x))
}

/// One line of a log-log plot (`log_log`): its points, a text tag per point (or none), and an optional shaded band
/// (low, high) across the line's x range.
pub struct LogLine {
    pub label: String,
    pub colour: plotters::style::RGBColor,
    pub points: Vec<(f64, f64)>,
    pub tags: Vec<String>,
    pub band: Option<(f64, f64)>,
}

/// How an axis writes its tick labels.
pub type TickFormat = fn(&f64) -> String;

/// A log-log PNG of lines with points (the tradeoff plot, the benchmark's scaling plot): axes padded by `pad` (a
/// factor) about the points, labels formatted by `x_fmt` / `y_fmt`, the legend at `legend`.
pub fn log_log(
    path: &Path,
    caption: &str,
    (x_desc, y_desc): (&str, &str),
    (x_fmt, y_fmt): (TickFormat, TickFormat),
    ((x_pad, y_lo, y_hi), legend): ((f64, f64, f64), plotters::chart::SeriesLabelPosition),
    lines: &[LogLine],
) -> Result<(), String> {
    use plotters::prelude::*;
    let text = register_font();
    let all = lines.iter().flat_map(|l| l.points.iter());
    let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, 0.0f64, f64::INFINITY, 0.0f64);
    for &(x, y) in all {
        (x0, x1, y0, y1) = (x0.min(x), x1.max(x), y0.min(y), y1.max(y));
    }
    if !x0.is_finite() || !y0.is_finite() {
        return Err(format!("{}: nothing to plot", path.display()));
    }
    let root = BitMapBackend::new(path, (900, 600)).into_drawing_area();
    let e = |e: &dyn std::fmt::Display| format!("{}: {e}", path.display());
    root.fill(&WHITE).map_err(|x| e(&x))?;
    let mut builder = ChartBuilder::on(&root);
    builder.margin(20);
    if text {
        builder
            .caption(caption, ("sans-serif", 22))
            .x_label_area_size(45)
            .y_label_area_size(70);
    }
    let mut chart = builder
        .build_cartesian_2d(
            (x0 / x_pad..x1 * x_pad).log_scale(),
            (y0 / y_lo..(y1 * y_hi).max(y0 * 10.0)).log_scale(),
        )
        .map_err(|x| e(&x))?;
    if text {
        chart
            .configure_mesh()
            .x_desc(x_desc)
            .y_desc(y_desc)
            .x_label_formatter(&x_fmt)
            .y_label_formatter(&y_fmt)
            .draw()
            .map_err(|x| e(&x))?;
    }
    for line in lines.iter().filter(|l| !l.points.is_empty()) {
        let colour = line.colour;
        if let Some((lo, hi)) = line.band {
            let a = line
                .points
                .iter()
                .map(|p| p.0)
                .fold(f64::INFINITY, f64::min);
            let b = line.points.iter().map(|p| p.0).fold(0.0, f64::max);
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(a, lo), (b.max(a * 1.01), hi)],
                    colour.mix(0.12).filled(),
                )))
                .map_err(|x| e(&x))?;
        }
        let drawn = chart
            .draw_series(LineSeries::new(line.points.iter().copied(), colour))
            .map_err(|x| e(&x))?;
        if text {
            drawn
                .label(line.label.as_str())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour));
        }
        chart
            .draw_series(
                line.points
                    .iter()
                    .map(|&p| Circle::new(p, 4, colour.filled())),
            )
            .map_err(|x| e(&x))?;
        if text && !line.tags.is_empty() {
            chart
                .draw_series(
                    line.points
                        .iter()
                        .zip(&line.tags)
                        .map(|(&p, tag)| Text::new(tag.clone(), p, ("sans-serif", 13).into_font())),
                )
                .map_err(|x| e(&x))?;
        }
    }
    if text {
        chart
            .configure_series_labels()
            .position(legend)
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|x| e(&x))?;
    }
    root.present().map_err(|x| e(&x))
}

/// A font for the plot's text, from the system's DejaVu (plotters draws no text without one).
pub fn register_font() -> bool {
    for path in [
        "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
        "/usr/share/fonts/TTF/DejaVuSans.ttf",
        "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    ] {
        if let Ok(bytes) = std::fs::read(path) {
            let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
            if plotters::style::register_font(
                "sans-serif",
                plotters::style::FontStyle::Normal,
                bytes,
            )
            .is_ok()
            {
                return true;
            }
        }
    }
    false
}
