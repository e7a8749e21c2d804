//! PNG plots of suite results (plotters, bitmap backend, the DejaVu Sans font shipped in
//! `assets/fonts/`): pose error per task for plan and simulation, evaluations, and time.

use crate::suite::TaskResult;
use plotters::coord::Shift;
use plotters::drawing::DrawingAreaErrorKind;
use plotters::prelude::*;
use std::path::{Path, PathBuf};

const FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

/// Why a plot could not be drawn.
#[derive(Debug, thiserror::Error)]
#[error("{file}: cannot draw the plot: {message}")]
pub struct PlotError {
    /// The PNG file.
    pub file: PathBuf,
    /// What plotters said.
    pub message: String,
}

fn register_font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        // Only fails on a malformed font, and the shipped one is checked by a unit test.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

/// One bar chart of `values` per task in `area`.
fn bars<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    title: &str,
    names: &[String],
    values: &[f64],
    color: RGBColor,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let finite: Vec<f64> = values
        .iter()
        .map(|v| if v.is_finite() { *v } else { 0.0 })
        .collect();
    let top = finite.iter().copied().fold(0.0, f64::max).max(1e-6) * 1.15;
    let n = names.len();
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 18))
        .margin(8)
        .x_label_area_size(24)
        .y_label_area_size(52)
        .build_cartesian_2d((0..n.saturating_sub(1)).into_segmented(), 0.0..top)?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(n)
        .x_label_formatter(&|x| match x {
            SegmentValue::CenterOf(i) => names.get(*i).cloned().unwrap_or_default(),
            _ => String::new(),
        })
        .label_style(("sans-serif", 13))
        .draw()?;
    chart.draw_series(
        Histogram::vertical(&chart)
            .style(color.filled())
            .margin(12)
            .data(finite.iter().enumerate().map(|(i, v)| (i, *v))),
    )?;
    Ok(())
}

/// One bar chart of a figure.
pub(crate) struct Panel {
    pub title: String,
    pub values: Vec<f64>,
    pub color: RGBColor,
}

/// A figure of `panels` in `cols` columns, one bar per name, written to `file`.
pub(crate) fn draw(
    file: &Path,
    size: (u32, u32),
    panels: &[Panel],
    names: &[String],
    cols: usize,
) -> Result<PathBuf, PlotError> {
    register_font();
    let err = |e: &dyn std::fmt::Display| PlotError {
        file: file.to_path_buf(),
        message: e.to_string(),
    };
    // Drawn to a temporary file beside `file` and renamed: a kill never leaves half a plot.
    let temp = crate::atomic::temp_beside(file);
    let drawn = paint(&temp, size, panels, names, cols).map_err(|e| err(&e));
    match drawn {
        Ok(()) => crate::atomic::publish(&temp, file).map_err(|e| err(&e))?,
        Err(e) => {
            let _ = std::fs::remove_file(&temp);
            return Err(e);
        }
    }
    Ok(file.to_path_buf())
}

/// Paints the figure into the PNG file `file`.
fn paint(
    file: &Path,
    size: (u32, u32),
    panels: &[Panel],
    names: &[String],
    cols: usize,
) -> Result<(), Box<dyn std::error::Error>> {
    let root = BitMapBackend::new(file, size).into_drawing_area();
    root.fill(&WHITE)?;
    let rows = panels.len().div_ceil(cols);
    let areas = root.split_evenly((rows, cols));
    for (p, area) in panels.iter().zip(&areas) {
        bars(area, &p.title, names, &p.values, p.color)?;
    }
    root.present()?;
    Ok(())
}

/// Part `i` of an error pair; a missing one draws as no bar.
fn part(error: Option<[f64; 2]>, i: usize) -> f64 {
    error.map_or(0.0, |e| e[i])
}

/// Writes `pose_error.png`, `evaluations.png` and `time.png` into `dir`; returns their paths.
pub fn suite_plots(results: &[TaskResult], dir: &Path) -> Result<Vec<PathBuf>, PlotError> {
    let names: Vec<String> = results.iter().map(|r| r.task.clone()).collect();
    let pick = |f: &dyn Fn(&TaskResult) -> f64| results.iter().map(f).collect::<Vec<f64>>();
    let blue = RGBColor(60, 120, 220);
    let orange = RGBColor(230, 130, 40);
    let green = RGBColor(60, 170, 90);
    let panel = |title: &str, values, color| Panel {
        title: title.to_string(),
        values,
        color,
    };
    Ok(vec![
        draw(
            &dir.join("pose_error.png"),
            (1000, 640),
            &[
                panel(
                    "plan: position error [cm]",
                    pick(&|r| part(r.plan_error, 0)),
                    blue,
                ),
                panel(
                    "simulation: position error [cm]",
                    pick(&|r| part(r.sim_error, 0)),
                    orange,
                ),
                panel(
                    "plan: angle error [deg]",
                    pick(&|r| part(r.plan_error, 1)),
                    blue,
                ),
                panel(
                    "simulation: angle error [deg]",
                    pick(&|r| part(r.sim_error, 1)),
                    orange,
                ),
            ],
            &names,
            2,
        )?,
        draw(
            &dir.join("evaluations.png"),
            (700, 360),
            &[panel(
                "evaluations to the first feasible plan",
                pick(&|r| r.evaluations as f64),
                green,
            )],
            &names,
            1,
        )?,
        draw(
            &dir.join("time.png"),
            (1000, 360),
            &[
                panel("planning time [s]", pick(&|r| r.plan_time_s), blue),
                panel("execution wall time [s]", pick(&|r| r.sim_time_s), orange),
            ],
            &names,
            2,
        )?,
    ])
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_shipped_font_registers() {
        assert!(
            plotters::style::register_font(
                "test-font",
                plotters::style::FontStyle::Normal,
                super::FONT
            )
            .is_ok()
        );
    }
}
